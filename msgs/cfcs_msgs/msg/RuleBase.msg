# The learner on /cfcs/rules: the whole rule base, the SLGA's best sequences and the last decision.
std_msgs/Header header
uint64 step               # decisions made so far
uint64 episode            # episodes ended so far
bool learning             # false: acting only, nothing is learned
int32 fired_rule          # index of the rule that fired last, -1 before the first decision
float32 fired_ir_degree   # its IR matching degree
float32 fired_camera_degree # its camera matching degree
bool fired_biased         # it was chosen through the bias interaction
bool fired_covered        # it was created by covering for this perception
uint32 matched_rules      # rules with a non-zero matching degree at the last decision
Rule[] rules
Sequence[] best_sequences
uint64 ga_runs
uint64 replacements
uint64 covers
