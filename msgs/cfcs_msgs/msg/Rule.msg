# One fuzzy classifier rule (Handa et al. 2001, section 2.1): IF the six front IR readings
# match their triangles AND the camera image matches the pyramid THEN drive the wheels.
uint32 index              # position in the rule base; stable while the rule lives
uint64 uid                # unique id; a rule replaced by the rule GA gets a new one
bool[6] ir_dont_care      # true: this IR gene matches every reading ("#")
float32[6] ir_centre      # triangle centres of the IR genes, normalised reading in [0, 1]
float32 camera_u          # pyramid centre: image column, 0 = left edge, 1 = right edge
float32 camera_v          # pyramid centre: image row, 0 = top, 1 = bottom
float32[3] camera_colour  # pyramid colour vector, RGB in [0, 1]
float32 left              # left wheel action in [-1, 1] of the maximum wheel speed
float32 right             # right wheel action in [-1, 1]
float64 strength          # profit-sharing strength
uint64 activations        # times fired
uint64 episodes           # episodes in which it fired
uint64 born_at            # decision step at which it was created
bool biased               # in the SLGA's best sequences (the bias interaction)
