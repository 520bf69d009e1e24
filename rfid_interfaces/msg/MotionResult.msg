# What the motion executor did with one MotionCommand window: done, aborted (and why) or
# refused, with the turn and distance it executed, measured by odometry. Units and frames
# follow REP 103.

# status. NONE is the zero value and never published.
uint8 STATUS_NONE=0
# The turn and the distance were executed within the executor's tolerances.
uint8 STATUS_DONE=1
# The window ended before its motion was done (see reason).
uint8 STATUS_ABORTED=2
# The command was never executed (invalid, stale, no odometry: see message).
uint8 STATUS_REFUSED=3

# reason (NONE for DONE).
uint8 REASON_NONE=0
# A STOP came.
uint8 REASON_STOP=1
# A new MOVE replaced the window.
uint8 REASON_REPLACED=2
# The window's duration ran out first.
uint8 REASON_DURATION=3
# Odometry went stale: the executor never drives blind.
uint8 REASON_ODOM_STALE=4
# No live writer of cmd_motion until the window's end.
uint8 REASON_COMMANDER_LOST=5
# The executor shut down.
uint8 REASON_SHUTDOWN=6
# The command was refused (STATUS_REFUSED).
uint8 REASON_INVALID=7
# The safety input (safety_stop) said stop.
uint8 REASON_SAFETY_STOP=8
# Odometry jumped further than the base can move in one step (a reset, a second source).
uint8 REASON_ODOM_JUMP=9
# The base did not follow the commands (stuck, inverted, another type on cmd_vel).
uint8 REASON_NOT_FOLLOWING=10
# Nothing on cmd_vel takes the executor's commands (no subscriber, or of another type).
uint8 REASON_NO_BASE=11

# stamp: when the window ended; frame_id: the odometry frame.
std_msgs/Header header
uint8 status
uint8 reason
# The command as it came (its stamp, scan_id and values, NaN included when refused).
builtin_interfaces/Time command_stamp
uint32 scan_id
float64 heading
float64 distance
float64 duration
# What was executed: the turn (rad, CCW positive) and the distance made good along the
# commanded direction (m), from odometry; and how long the window ran (s).
float64 executed_turn
float64 executed_distance
float64 elapsed
# In words, for people (programs read status and reason).
string message
