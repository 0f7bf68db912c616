# Distributed branch-force setpoint for one control step (Dou et al. eqs. 43-49).
# tau = (F_q1 .. F_q6, M_c) solves G tau = F' for the generalized force F'.

uint8 METHOD_WLS = 0            # weighted least squares, tau = W^-1 G^T (G W^-1 G^T)^-1 F'
uint8 METHOD_NON_REDUNDANT = 1  # branch 6 removed, G square
uint8 METHOD_MINIMAX = 2        # exact minimum of the largest |F_qi|

std_msgs/Header header          # stamp: the sim time t_k this setpoint is for
uint64 step                     # control step index k
uint8 method
float64[6] branch_force         # F_q1..F_q6 along the rails [N]
float64 constraint_torque       # M_c carried by the UPU branch about gamma [N m]
float64[6] generalized_force    # F' (x, y, z [N]; alpha, beta, gamma [N m])
float64 condition_number        # 2-norm condition number of G at this pose
float64 residual                # |G tau - F'| [N]
