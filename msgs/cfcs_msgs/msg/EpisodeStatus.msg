# An episode of the simulated robot: published at reset and when it ends.
uint8 RUNNING = 0
uint8 SUCCESS = 1
uint8 TIMEOUT = 2
std_msgs/Header header
uint64 episode            # number given at reset
uint64 seed               # world seed of the episode
uint8 outcome
uint32 steps
uint32 collisions         # steps in contact with a wall or obstacle
float64 reward            # sum of rewards so far
float32 distance_to_light # metres, robot centre to light centre
