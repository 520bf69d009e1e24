# One control window for the base: turn in place by `heading`, then drive `distance` straight.
# Units and frames follow REP 103 (the paper's u_theta is -heading).

# Stop now and hold still. The zero value, so a default-constructed command is safe.
uint8 STOP=0
uint8 MOVE=1

# Why a STOP was sent, for programs (the `reason` text is for people). A MOVE has NONE.
# The approach goes on after HOLD (a fault it waits out); every other outcome ends it.
uint8 OUTCOME_NONE=0
uint8 OUTCOME_ARRIVED=1
uint8 OUTCOME_NOT_FOUND=2
uint8 OUTCOME_FAILED=3
uint8 OUTCOME_HOLD=4
uint8 OUTCOME_CANCELED=5
uint8 OUTCOME_SHUTDOWN=6

# stamp: when the command was issued; frame_id: the robot's base frame.
std_msgs/Header header
uint8 mode
uint8 outcome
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
# Why the planner stopped, in words (arrived, tag not found, stale estimate, cancelled,
# shutdown...); empty for MOVE.
string reason
