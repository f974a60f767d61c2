// ViSP's side of the control-step comparison in BENCHMARKS.md: the same
// classic IBVS step servod's `cargo bench -p daemon --bench latency` times,
// computed by ViSP 3.5's vpServo (EYEINHAND_L_cVe_eJe, current interaction
// matrix, λ = 0.5), on the Viper s850 model at the bench's joint position,
// with m/2 points on a plane 0.5 m ahead. Also the m×6 pseudo-inverse alone
// (vpMatrix::pseudoInverse, ViSP's SVD); and the same at 7 joints.
//
// Build and run: daemon/benches/visp/run.sh (Debian's libvisp-vs-dev).
// Prints one Markdown row per case: median and p99 over 20 000 timed calls
// after 2 000 warm-up calls, µs.

#include <visp3/core/vpHomogeneousMatrix.h>
#include <visp3/core/vpMatrix.h>
#include <visp3/core/vpVelocityTwistMatrix.h>
#include <visp3/robot/vpViper850.h>
#include <visp3/visual_features/vpFeaturePoint.h>
#include <visp3/vs/vpServo.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

namespace {

const int WARM_UP = 2000;
const int CALLS = 20000;

template <class F> void measure(const char *name, int m, int n, F f) {
  for (int i = 0; i < WARM_UP; ++i)
    f();
  std::vector<double> t(CALLS);
  for (int i = 0; i < CALLS; ++i) {
    auto t0 = std::chrono::steady_clock::now();
    f();
    t[i] = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  }
  std::sort(t.begin(), t.end());
  auto at = [&](double q) { return t[static_cast<size_t>(std::lround((t.size() - 1) * q))]; };
  std::printf("| ViSP 3.5 | %s | %dx%d | %.2f | %.2f |\n", name, m, n, at(0.5), at(0.99));
}

// n points on a grid of a plane at depth z, normalized coordinates.
void points(int n, double z, double shift, std::vector<vpFeaturePoint> &out) {
  int cols = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(n))));
  out.resize(n);
  for (int i = 0; i < n; ++i) {
    double x = -0.1 + 0.2 * (i % cols) / std::max(1, cols - 1) + shift;
    double y = -0.1 + 0.2 * (i / cols) / std::max(1, cols - 1) - 0.5 * shift;
    out[i].buildFrom(x, y, z);
  }
}

// `joints` = 7: the Viper's eJe with a seventh column (a combination of the
// others, as a redundant arm's eJe is 6×7 of rank 6), so ViSP's law runs an
// m×7 task of the same structure as the Panda's.
void control_step(int n_points, int joints) {
  vpViper850 robot;
  vpColVector q(6);
  const double q0[6] = {0.1, -0.6, 0.5, 0.2, 0.7, -0.3};
  for (int i = 0; i < 6; ++i)
    q[i] = q0[i];
  vpMatrix eJe;
  robot.get_eJe(q, eJe);
  if (joints == 7) {
    vpMatrix e7(6, 7);
    for (int r = 0; r < 6; ++r) {
      for (int c = 0; c < 6; ++c)
        e7[r][c] = eJe[r][c];
      e7[r][6] = 0.5 * eJe[r][1] - 0.3 * eJe[r][4];
    }
    eJe = e7;
  }
  vpHomogeneousMatrix eMc;
  robot.get_eMc(eMc);
  vpVelocityTwistMatrix cVe(eMc.inverse());

  std::vector<vpFeaturePoint> s, sd;
  points(n_points, 0.55, 0.02, s);
  points(n_points, 0.5, 0.0, sd);
  vpServo task;
  task.setServo(vpServo::EYEINHAND_L_cVe_eJe);
  task.setInteractionMatrixType(vpServo::CURRENT);
  task.setLambda(0.5);
  task.set_cVe(cVe);
  task.set_eJe(eJe);
  for (int i = 0; i < n_points; ++i)
    task.addFeature(s[i], sd[i]);
  vpColVector dq;
  measure("vpServo::computeControlLaw", 2 * n_points, joints,
          [&] { dq = task.computeControlLaw(); });

  // The pseudo-inverse of the task Jacobian alone, as ViSP's law takes it.
  vpMatrix J = task.getTaskJacobian();
  vpMatrix Jp;
  measure("vpMatrix::pseudoInverse", 2 * n_points, joints, [&] { J.pseudoInverse(Jp, 1e-6); });
}

} // namespace

int main() {
  std::printf("| engine | case | J | median µs | p99 µs |\n|---|---|---|---|---|\n");
  for (int joints : {6, 7})
    for (int n : {4, 7, 12, 48})
      control_step(n, joints);
  return 0;
}
