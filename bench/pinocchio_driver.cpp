// Callgrind driver for Pinocchio's C++ ABA, RNEA and CRBA on a standard-DH arm, counted as
// count_driver.c counts ours: instructions per call = (Ir(reps) - Ir(0)) / reps.
//
//   g++ -O2 -DNDEBUG -std=c++17 -I<pin include> -I<eigen> pinocchio_driver.cpp -o driver (flags: bench/run.py)
//   driver ALGO REPS ARM POINTS       ALGO: aba, rnea or crba
// ARM: native doubles [n, gx, gy, gz], then per joint [a, alpha, d, theta_offset, mass,
//   com x y z, inertia ixx iyy izz ixy ixz iyz (about the COM, in DH frame i), armature].
// POINTS: records of 3n doubles (q, v, tau-or-a); call k uses record k % P and adds 1e-7
//   to q[0], so nothing is hoisted out of the loop.  Prints the last result's sum.
// The arm, as bench/README.md says: joint i+1 placed at Tz(d_i) Tx(a_i) Rx(alpha_i)
// Rz(theta_offset_{i+1}) in joint i's frame, link i's inertia attached to joint i at
// Tz(d_i) Tx(a_i) Rx(alpha_i), armature in model.armature.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>

static std::vector<double> read_doubles(const char* path) {
  FILE* f = std::fopen(path, "rb");
  if (!f) { std::perror(path); std::exit(2); }
  std::vector<double> data;
  double x;
  while (std::fread(&x, sizeof x, 1, f) == 1) data.push_back(x);
  std::fclose(f);
  return data;
}

static pinocchio::SE3 dh_link(double a, double alpha, double d) {
  using namespace pinocchio;
  SE3 tz(SE3::Matrix3::Identity(), SE3::Vector3(0, 0, d));
  SE3 tx(SE3::Matrix3::Identity(), SE3::Vector3(a, 0, 0));
  SE3 rx(Eigen::AngleAxisd(alpha, Eigen::Vector3d::UnitX()).toRotationMatrix(), SE3::Vector3::Zero());
  return tz * tx * rx;
}

static pinocchio::SE3 rot_z(double angle) {
  return pinocchio::SE3(Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix(),
                        pinocchio::SE3::Vector3::Zero());
}

static pinocchio::Model dh_model(const std::vector<double>& arm) {
  using namespace pinocchio;
  const int n = static_cast<int>(arm[0]);
  Model model;
  model.gravity.linear(Eigen::Vector3d(arm[1], arm[2], arm[3]));
  Eigen::VectorXd armature(n);
  JointIndex parent = 0;
  SE3 placement = SE3::Identity();       // of the next joint in its parent's frame
  for (int i = 0; i < n; ++i) {
    const double* j = &arm[4 + 15 * i];
    const double a = j[0], alpha = j[1], d = j[2], offset = j[3], mass = j[4];
    Eigen::Matrix3d inertia;
    inertia << j[8], j[11], j[12], j[11], j[9], j[13], j[12], j[13], j[10];
    parent = model.addJoint(parent, JointModelRZ(), placement * rot_z(offset), "joint" + std::to_string(i + 1));
    const SE3 link = dh_link(a, alpha, d);
    model.appendBodyToJoint(parent, Inertia(mass, Eigen::Vector3d(j[5], j[6], j[7]), inertia), link);
    armature[i] = j[14];
    placement = link;
  }
  model.armature = armature;
  return model;
}

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: %s aba|rnea|crba REPS ARM POINTS\n", argv[0]);
    return 2;
  }
  const std::string algo = argv[1];
  const long reps = std::atol(argv[2]);
  pinocchio::Model model = dh_model(read_doubles(argv[3]));
  pinocchio::Data data(model);
  const std::vector<double> points = read_doubles(argv[4]);
  const int n = model.nq;
  const long records = static_cast<long>(points.size()) / (3 * n);
  if (records < 1) { std::fprintf(stderr, "no points\n"); return 2; }
  std::vector<Eigen::VectorXd> q(records), v(records), u(records);
  for (long r = 0; r < records; ++r) {
    q[r] = Eigen::Map<const Eigen::VectorXd>(&points[3 * n * r], n);
    v[r] = Eigen::Map<const Eigen::VectorXd>(&points[3 * n * r + n], n);
    u[r] = Eigen::Map<const Eigen::VectorXd>(&points[3 * n * r + 2 * n], n);
  }
  double sum = 0;
  for (long k = 0; k < reps; ++k) {
    const long r = k % records;
    q[r][0] += 1e-7;
    if (algo == "aba") sum = pinocchio::aba(model, data, q[r], v[r], u[r]).sum();
    else if (algo == "rnea") sum = pinocchio::rnea(model, data, q[r], v[r], u[r]).sum();
    else sum = pinocchio::crba(model, data, q[r]).sum();
  }
  std::printf("%.17g\n", sum);
  return 0;
}
