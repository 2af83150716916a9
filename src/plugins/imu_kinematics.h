// imu_kinematics.h - the IMU's sensor values from the gimbal's hinge states (imu_kinematics.c),
// shared by the Python read-out (through ctypes) and the engine-side controller (controller.c).

#ifndef FINROCKET_IMU_KINEMATICS_H_
#define FINROCKET_IMU_KINEMATICS_H_

void finrocket_imu_read(int nlink, const double* link_quat, const double* link_axis,
                        const int* link_qadr, const int* link_dadr, const double* link_qpos0,
                        const double* tunnel_quat, const double* site_quat, double cutoff, int n,
                        int nq, int nv, const double* qpos, const double* qvel, int nsensordata,
                        int quat_adr, int gyro_adr, double* sensordata, double* rates);

#endif  // FINROCKET_IMU_KINEMATICS_H_
