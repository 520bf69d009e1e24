# One control window for the base: turn in place by `heading`, then drive `distance` straight.
# Units and frames follow REP 103 (the paper's u_theta is -heading).

uint8 MOVE=0
# Stop now and hold still. Sent on arrival, on failure, on cancel and at shutdown.
uint8 STOP=1

# stamp: when the command was issued; frame_id: the robot's base frame.
std_msgs/Header header
uint8 mode
# Turn in place first (rad, CCW positive, within [-pi, pi]).
float64 heading
# Then drive straight ahead (m, >= 0).
float64 distance
# The control window (s): the base completes the motion within it.
float64 duration
# The plan's second window, for display; not executed.
float64 next_heading
float64 next_distance
# Planner cost of the plan (0 when not applicable).
float64 cost
# scan_id of the estimate the command was planned from.
uint32 scan_id
# Why the planner stopped (arrived, tag not found, stale estimate, cancelled, shutdown...);
# empty for MOVE.
string reason
