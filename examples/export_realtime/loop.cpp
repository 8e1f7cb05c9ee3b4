// A 1 kHz control loop around the exported UR5e circle controller (examples/export_realtime):
// every millisecond it sets the circle's target through the typed setters, steps the
// controller, integrates the command as a simulated arm and records how long the step
// took. Prints the median and the worst step latency over a fixed number of cycles.
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "ur5e_circle.h"

namespace {
const double kPeriod = 1e-3;  // s: 1 kHz
const double kRadius = 0.1, kLap = 4.0;  // m, s: the circle demo's

double seconds(const timespec& t) { return t.tv_sec + 1e-9 * t.tv_nsec; }

timespec later(timespec t, long nanoseconds) {
  t.tv_nsec += nanoseconds;
  while (t.tv_nsec >= 1000000000L) {
    t.tv_nsec -= 1000000000L;
    ++t.tv_sec;
  }
  return t;
}
}  // namespace

int main(int argc, char** argv) {
  const long cycles = argc > 1 ? std::atol(argv[1]) : 5000;
  // the UR5e's neutral pose and the circle's centre (export_realtime.py passes them)
  double q[UR5E_CIRCLE_NQ] = {0.0, -1.5707963267948966, 1.5707963267948966, -1.5707963267948966,
                              -1.5707963267948966, 0.0};
  double centre[3] = {0.0, 0.0, 0.0}, qd[UR5E_CIRCLE_NQ];
  for (int i = 0; i < 3 && 2 + i < argc; ++i) centre[i] = std::atof(argv[2 + i]);
  const std::size_t size = ur5e_circle_workspace_size();
  ur5e_circle_workspace* ws = static_cast<ur5e_circle_workspace*>(std::malloc(size));
  if (!ws || ur5e_circle_init_checked(ws, size) != UR5E_CIRCLE_OK) return 1;
  std::vector<double> latency;
  latency.reserve(cycles);
  timespec next;
  clock_gettime(CLOCK_MONOTONIC, &next);
  for (long k = 0; k < cycles; ++k) {
    const double w = 2.0 * M_PI / kLap, t = k * kPeriod;
    const double pose[16] = {1, 0, 0, centre[0] + kRadius * std::cos(w * t),
                             0, 1, 0, centre[1] + kRadius * std::sin(w * t),
                             0, 0, 1, centre[2],
                             0, 0, 0, 1};
    const double twist[6] = {-kRadius * w * std::sin(w * t), kRadius * w * std::cos(w * t), 0, 0, 0, 0};
    ur5e_circle_set_position_task_0_target(ws, pose);
    ur5e_circle_set_position_task_0_twist(ws, twist);
    timespec start, end;
    clock_gettime(CLOCK_MONOTONIC, &start);
    const int status = ur5e_circle_step(ws, q, kPeriod, qd);
    clock_gettime(CLOCK_MONOTONIC, &end);
    if (status != UR5E_CIRCLE_OK) {
      std::printf("cycle %ld: status %d\n", k, status);
      return 2;
    }
    latency.push_back(1e6 * (seconds(end) - seconds(start)));
    for (int j = 0; j < UR5E_CIRCLE_NQ; ++j) q[j] += kPeriod * qd[j];  // the simulated arm
    next = later(next, static_cast<long>(kPeriod * 1e9));
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
  }
  std::vector<double> sorted(latency);
  std::sort(sorted.begin(), sorted.end());
  std::printf("%ld cycles at 1 kHz: step latency median %.2f us, worst %.2f us\n", cycles,
              sorted[sorted.size() / 2], sorted.back());
  ur5e_circle_release(ws);
  std::free(ws);
  return 0;
}
