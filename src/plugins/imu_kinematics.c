// imu_kinematics.c - the IMU's sensor values from the gimbal's hinge states, for many states
// in one call (finrocket_sim/nonlinear/sensors.py calls it through ctypes; not a plugin).
//
// The chain from the tunnel to the imu site: each link is a body's fixed turn (a quaternion)
// or a hinge (axis, qpos and dof addresses, reference angle). The orientation is the product
// of the links in the engine's order; the angular velocity in the world is the sum of each
// hinge's axis, turned into the world, times its rate. Written as the engine writes its
// quaternion products and rotations (no fused multiply-adds: setup.py builds with
// -ffp-contract=off), and one state at a time, so a state gives the same bits alone or in a
// batch.

#include <math.h>

#include "imu_kinematics.h"

#define EXPORT __attribute__((visibility("default")))

// a b (Hamilton product), quaternions w x y z
static void qmul(double out[4], const double a[4], const double b[4]) {
  double r[4];
  r[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
  r[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
  r[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
  r[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
  for (int k = 0; k < 4; k++) {
    out[k] = r[k];
  }
}


static void unit(double q[4]) {
  double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (int k = 0; k < 4; k++) {
    q[k] = q[k] / n;
  }
}


static void cross(double out[3], const double a[3], const double b[3]) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}


// v turned by the unit quaternion q (q v q*), or by its inverse
static void rotate(double out[3], const double q[4], const double v[3], int inverse) {
  double u[3], t[3], ut[3];
  for (int k = 0; k < 3; k++) {
    u[k] = inverse ? -q[k + 1] : q[k + 1];
  }
  cross(t, u, v);
  for (int k = 0; k < 3; k++) {
    t[k] = 2.0 * t[k];
  }
  cross(ut, u, t);
  for (int k = 0; k < 3; k++) {
    out[k] = v[k] + q[0] * t[k] + ut[k];
  }
}


// For each of n states (qpos rows of nq, qvel rows of nv): the imu_quat sensor (the site's
// orientation) and the imu_gyro sensor (the site's angular velocity in its own axes, clipped
// at +-cutoff where cutoff > 0) into sensordata rows of nsensordata at quat_adr and gyro_adr,
// and the body rates (the last link's angular velocity in its own axes) into rates rows of 3.
// Link k: a fixed turn link_quat[4k..] where link_qadr[k] < 0, else a hinge of axis
// link_axis[3k..] at qpos address link_qadr[k], dof address link_dadr[k], reference angle
// link_qpos0[k].
EXPORT void finrocket_imu_read(int nlink, const double* link_quat, const double* link_axis,
                               const int* link_qadr, const int* link_dadr,
                               const double* link_qpos0, const double* tunnel_quat,
                               const double* site_quat, double cutoff, int n, int nq, int nv,
                               const double* qpos, const double* qvel, int nsensordata,
                               int quat_adr, int gyro_adr, double* sensordata, double* rates) {
  for (int i = 0; i < n; i++) {
    const double* pos = qpos + (long)i * nq;
    const double* vel = qvel + (long)i * nv;
    double q[4] = {tunnel_quat[0], tunnel_quat[1], tunnel_quat[2], tunnel_quat[3]};
    double omega[3] = {0.0, 0.0, 0.0};
    for (int k = 0; k < nlink; k++) {
      if (link_qadr[k] < 0) {
        qmul(q, q, link_quat + 4 * k);
        continue;
      }
      const double* axis = link_axis + 3 * k;
      double half = 0.5 * (pos[link_qadr[k]] - link_qpos0[k]);
      double c = cos(half), s = sin(half);
      double hinge[4] = {c, s * axis[0], s * axis[1], s * axis[2]};
      qmul(q, q, hinge);
      unit(q);
      double world[3];  // the hinge axis in the world
      rotate(world, q, axis, 0);
      double rate = vel[link_dadr[k]];
      for (int j = 0; j < 3; j++) {
        omega[j] = omega[j] + world[j] * rate;
      }
    }
    double site[4];
    qmul(site, q, site_quat);
    unit(site);
    double gyro[3];
    rotate(rates + 3L * i, q, omega, 1);
    rotate(gyro, site, omega, 1);
    double* out = sensordata + (long)i * nsensordata;
    for (int j = 0; j < 3; j++) {
      double g = gyro[j];
      if (cutoff > 0) {  // NaN stays NaN
        g = g < -cutoff ? -cutoff : (g > cutoff ? cutoff : g);
      }
      out[gyro_adr + j] = g;
    }
    for (int j = 0; j < 4; j++) {
      out[quat_adr + j] = site[j];
    }
  }
}
