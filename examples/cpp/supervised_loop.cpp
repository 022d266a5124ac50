// A supervised control loop, as a C++ driver would run it: build a track and its kernel once, then
// at 10 Hz let a (random) agent propose steering, supervise it, and drive the vehicle model with
// the applied command. Prints how often the supervisor stepped in and that the car never crashed.
#include <supsafe/supsafe.hpp>

#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <vector>

namespace {

constexpr double kPi = 3.14159265358979323846;

// A ring corridor 1.8 m wide around a 3.5 m radius, on a 10 m × 10 m map at 5 cm per cell.
supsafe::OccupancyGrid ring_track() {
  const double res = 0.05, half = 5.0;
  const int n = static_cast<int>(2 * half / res);
  std::vector<std::uint8_t> free(static_cast<std::size_t>(n) * n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const double r = std::hypot(-half + (i + 0.5) * res, -half + (j + 0.5) * res);
      free[static_cast<std::size_t>(j) * n + i] = r > 2.6 && r < 4.4;
    }
  return supsafe::OccupancyGrid(n, n, res, {-half, -half, 0.0}, free);
}

supsafe::Centerline ring_centerline() {
  Eigen::MatrixX2d pts(200, 2);
  for (int k = 0; k < 200; ++k) {
    const double a = 2 * kPi * k / 200;
    pts(k, 0) = 3.5 * std::cos(a);
    pts(k, 1) = 3.5 * std::sin(a);
  }
  return supsafe::Centerline(pts);
}

}  // namespace

int main() {
  const supsafe::OccupancyGrid grid = ring_track();
  auto kernel = std::make_shared<supsafe::ViabilityKernel>(
      supsafe::ViabilityKernel::build(grid, supsafe::KernelParams::robust()));
  std::printf("kernel: %d x %d cells x %d headings x %d steering bins, %.1f %% of drivable states safe, %.2f s\n",
              kernel->nx(), kernel->ny(), kernel->headings(), kernel->steer_bins(),
              100.0 * kernel->stats().safe_fraction(), kernel->stats().build_seconds);

  supsafe::Supervisor supervisor(kernel, ring_centerline());
  supsafe::Vehicle car(kernel->params().vehicle);
  supsafe::State start = supsafe::State::Zero();
  start[supsafe::kX] = 3.5;
  start[supsafe::kYaw] = kPi / 2;
  car.reset(start);

  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> agent(-0.4, 0.4);
  int interventions = 0, stops = 0, collisions = 0;
  const int planner_steps = 600;  // 60 s at 10 Hz
  for (int k = 0; k < planner_steps; ++k) {
    const supsafe::Decision d = supervisor.supervise(car.state(), {agent(rng), 2.0});
    interventions += d.status == supsafe::SupervisorStatus::Intervened;
    stops += d.status == supsafe::SupervisorStatus::NoSafeAction;
    for (int p = 0; p < 10; ++p) {
      car.step(d.applied.steer, d.applied.speed);
      const supsafe::State& x = car.state();
      collisions += grid.distance(x[supsafe::kX], x[supsafe::kY]) < 0.155;  // half the car's width
    }
  }
  std::printf("%d planner steps: %d interventions, %d stops, %d physics steps closer than half a car width to a wall\n",
              planner_steps, interventions, stops, collisions);
  return collisions == 0 && stops == 0 ? 0 : 1;
}
