# Following-error limits of axes 1-5 (pusupu_position_ctrl.following_error), on
# |reference - encoder| of the slider [m]. The three-loop baseline lags by about
# 3.1 mm on Dou's circle and IMC by 0.3 mm, so a 5 mm warning flags real trouble and
# a 20 mm fatal limit (a PMAC's Ixx11) stops a runaway axis long before the 0.15 m
# stroke ends.
warning_m: 0.005
fatal_m: 0.020
