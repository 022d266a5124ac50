#include "supsafe/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>

namespace supsafe {
namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("supsafe: SimulatorConfig: " + what);
}

std::uint64_t splitmix64(std::uint64_t x) noexcept {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

}  // namespace

void SimulatorConfig::validate() const {
  vehicle.validate();
  lidar.validate();
  require(std::isfinite(dt) && dt > 0.0, "dt must be finite and > 0, got " + std::to_string(dt));
  require(steer_delay_steps >= 0 && steer_delay_steps <= Vehicle::kMaxSteerDelay,
          "steer_delay_steps must be in [0, " + std::to_string(Vehicle::kMaxSteerDelay) + "], got " +
              std::to_string(steer_delay_steps));
  require(std::isfinite(footprint_margin), "footprint_margin must be finite");
  require(std::isfinite(ttc_threshold) && ttc_threshold > 0.0,
          "ttc_threshold must be finite and > 0, got " + std::to_string(ttc_threshold));
  require(std::isfinite(ttc_half_length) && ttc_half_length >= 0.0,
          "ttc_half_length must be finite and >= 0 (0: (lf + lr) / 2), got " + std::to_string(ttc_half_length));
  require(progress_window >= 1, "progress_window must be >= 1, got " + std::to_string(progress_window));
  require(num_threads >= 0 && num_threads <= 256, "num_threads must be in [0, 256], got " + std::to_string(num_threads));
}

// ---- worker threads ------------------------------------------------------------------------------
// A fixed set of threads created with the simulator. run() hands every thread one contiguous chunk
// of [0, n) and does chunk 0 itself; the job is a function pointer plus context, so dispatch
// allocates nothing.
class Simulator::Workers {
 public:
  using Job = void (*)(void* ctx, int begin, int end);

  explicit Workers(int threads) : size_(std::max(threads, 1)) {
    for (int t = 1; t < size_; ++t) threads_.emplace_back([this, t] { loop(t); });
  }
  ~Workers() {
    {
      std::lock_guard<std::mutex> lock(m_);
      stop_ = true;
    }
    wake_.notify_all();
    for (auto& th : threads_) th.join();
  }

  template <class F>
  void run(int n, F&& f) noexcept {
    if (size_ == 1 || n < 2) {
      f(0, n);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(m_);
      job_ = [](void* ctx, int b, int e) { (*static_cast<F*>(ctx))(b, e); };
      ctx_ = &f;
      n_ = n;
      busy_ = size_ - 1;
      ++generation_;
    }
    wake_.notify_all();
    f(0, chunk(0, n));
    std::unique_lock<std::mutex> lock(m_);
    done_.wait(lock, [this] { return busy_ == 0; });
  }

 private:
  int chunk(int t, int n) const noexcept { return static_cast<int>(static_cast<long long>(n) * (t + 1) / size_); }

  void loop(int t) {
    std::uint64_t seen = 0;
    for (;;) {
      Job job;
      void* ctx;
      int n;
      {
        std::unique_lock<std::mutex> lock(m_);
        wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
        if (stop_) return;
        seen = generation_;
        job = job_;
        ctx = ctx_;
        n = n_;
      }
      const int b = static_cast<int>(static_cast<long long>(n) * t / size_), e = chunk(t, n);
      if (b < e) job(ctx, b, e);
      {
        std::lock_guard<std::mutex> lock(m_);
        if (--busy_ == 0) done_.notify_one();
      }
    }
  }

  int size_;
  std::vector<std::thread> threads_;
  std::mutex m_;
  std::condition_variable wake_, done_;
  std::uint64_t generation_ = 0;
  bool stop_ = false;
  int busy_ = 0;
  Job job_ = nullptr;
  void* ctx_ = nullptr;
  int n_ = 0;
};

// ---- simulator -----------------------------------------------------------------------------------
namespace {
const SimulatorConfig& validated(const SimulatorConfig& c) {
  c.validate();
  return c;
}
}  // namespace

Simulator::Simulator(const OccupancyGrid& grid, const Centerline* centerline, const SimulatorConfig& config,
                     int num_cars, std::uint64_t seed)
    : config_(validated(config)),
      grid_(grid),
      lidar_(grid, config.lidar),
      footprint_(grid, config.vehicle.length, config.vehicle.width, config.footprint_margin),
      ttc_(config.lidar, 0.5 * config.vehicle.width,
           config.ttc_half_length > 0.0 ? config.ttc_half_length : 0.5 * (config.vehicle.lf + config.vehicle.lr),
           config.ttc_threshold) {
  if (num_cars < 1) throw std::invalid_argument("supsafe: Simulator: num_cars must be >= 1, got " + std::to_string(num_cars));
  if (centerline) centerline_.emplace(*centerline);
  const Vehicle proto(config_.vehicle, config_.integrator, config_.dt, config_.steer_delay_steps);
  cars_.resize(static_cast<std::size_t>(num_cars), Car{proto, CarStatus{}, std::mt19937_64{}, {}});
  for (int k = 0; k < num_cars; ++k) cars_[k].rng.seed(splitmix64(seed + 0x632BE59BD9B4E019ull * (k + 1)));
  scans_.assign(static_cast<std::size_t>(num_cars) * lidar_.num_beams(), 0.0);
  int threads = config_.num_threads == 0 ? static_cast<int>(std::thread::hardware_concurrency()) : config_.num_threads;
  workers_ = std::make_unique<Workers>(std::clamp(threads, 1, num_cars));
}

Simulator::~Simulator() = default;

StepStatus Simulator::reset(int car, const State& state, const Pending& pending) noexcept {
  if (car < 0 || car >= num_cars()) return StepStatus::InvalidCar;
  Car& c = cars_[car];
  c.vehicle.reset(state, pending);
  c.status = CarStatus{};
  project(car, true);
  c.status.progress = 0.0;
  if (config_.collision == CollisionRule::TTC) {
    double* buf = scans_.data() + static_cast<std::size_t>(car) * lidar_.num_beams();
    lidar_.scan(state[kX], state[kY], state[kYaw], buf);
  }
  c.status.collision = c.status.collided = check_collision(car);
  return StepStatus::Ok;
}

StepStatus Simulator::reset(int car, const State& state, double pending_steer) noexcept {
  Pending p;
  p.fill(pending_steer);
  return reset(car, state, p);
}

StepStatus Simulator::set_state(int car, const State& state, const Pending& pending) noexcept {
  if (car < 0 || car >= num_cars()) return StepStatus::InvalidCar;
  cars_[car].vehicle.reset(state, pending);
  project(car, false);
  return StepStatus::Ok;
}

StepStatus Simulator::seed(int car, std::uint64_t seed) noexcept {
  if (car < 0 || car >= num_cars()) return StepStatus::InvalidCar;
  cars_[car].rng.seed(seed);
  cars_[car].noise.reset();
  return StepStatus::Ok;
}

StepStatus Simulator::set_status(int car, const CarStatus& status) noexcept {
  if (car < 0 || car >= num_cars()) return StepStatus::InvalidCar;
  CarStatus& st = cars_[car].status;
  st = status;
  if (centerline_ && (st.segment < 0 || st.segment >= centerline_->size())) st.segment = 0;
  return StepStatus::Ok;
}

std::string Simulator::rng_state(int car) const {
  if (car < 0 || car >= num_cars()) throw std::out_of_range("supsafe: Simulator: car index out of range");
  std::ostringstream out;
  out << cars_[car].rng << ' ' << cars_[car].noise;
  return out.str();
}

void Simulator::set_rng_state(int car, const std::string& state) {
  if (car < 0 || car >= num_cars()) throw std::out_of_range("supsafe: Simulator: car index out of range");
  std::istringstream in(state);
  std::mt19937_64 rng;
  std::normal_distribution<double> noise;
  in >> rng >> noise;
  if (in.fail()) throw std::invalid_argument("supsafe: Simulator: not a noise-generator state");
  cars_[car].rng = rng;
  cars_[car].noise = noise;
}

void Simulator::project(int car, bool global) noexcept {
  if (!centerline_) return;
  CarStatus& st = cars_[car].status;
  const State& x = cars_[car].vehicle.state();
  const Eigen::Vector2d p(x[kX], x[kY]);
  if (!p.allFinite()) return;
  const CenterlineProjection pr = global ? centerline_->project(p)
                                         : centerline_->project_local(p, st.segment, config_.progress_window);
  const double length = centerline_->length();
  if (!global) {
    // Wrapped into [-L/2, L/2): crossing the start line forward adds a little, not -L.
    double ds = std::fmod(pr.s - st.s, length);
    if (ds >= 0.5 * length) ds -= length;
    if (ds < -0.5 * length) ds += length;
    st.progress += ds;
  }
  st.s = pr.s;
  st.lateral = pr.lateral;
  st.segment = pr.segment;
  while (st.progress >= (st.laps + 1) * length) {
    ++st.laps;
    st.last_lap_time = st.time - st.lap_start_time;
    st.lap_start_time = st.time;
  }
}

bool Simulator::check_collision(int car) noexcept {
  const State& x = cars_[car].vehicle.state();
  switch (config_.collision) {
    case CollisionRule::Footprint:
      return footprint_.collides(x[kX], x[kY], x[kYaw]);
    case CollisionRule::TTC:
      return ttc_.collides(last_scan(car), x[kSpeed]);
    case CollisionRule::Off:
      break;
  }
  return false;
}

void Simulator::add_noise(Car& c, double* r, int n) noexcept {
  const double sigma = config_.lidar.noise_std;
  if (sigma <= 0.0) return;
  for (int i = 0; i < n; ++i) r[i] += sigma * c.noise(c.rng);
}

void Simulator::physics_step(int car, double steer, double speed, bool scan) noexcept {
  Car& c = cars_[car];
  CarStatus& st = c.status;
  if (st.collided && config_.freeze_on_collision) return;
  c.vehicle.step(steer, speed);
  ++st.steps;
  st.time = static_cast<double>(st.steps) * config_.dt;  // no drift from summing dt
  const State& x = c.vehicle.state();
  if (scan || config_.collision == CollisionRule::TTC) {
    double* buf = scans_.data() + static_cast<std::size_t>(car) * lidar_.num_beams();
    lidar_.scan(x[kX], x[kY], x[kYaw], buf);
    add_noise(c, buf, lidar_.num_beams());
  }
  st.collision = check_collision(car);
  if (st.collision) {
    st.collided = true;
    if (config_.zero_state_on_collision) {
      State z = x;
      z[kSpeed] = z[kYaw] = z[kYawRate] = z[kSlip] = 0.0;
      const Pending pending = c.vehicle.pending_steer();
      c.vehicle.reset(z, pending);
    }
  }
  project(car, false);
}

void Simulator::step_cars(int begin, int end, const double* actions, int substeps, bool scan,
                          const std::uint8_t* active) noexcept {
  for (int car = begin; car < end; ++car) {
    if (active && !active[car]) continue;
    const double steer = actions[2 * car], speed = actions[2 * car + 1];
    for (int k = 0; k < substeps; ++k) physics_step(car, steer, speed, scan);
  }
}

StepStatus Simulator::step(const double* actions, int substeps, bool full_scan_each_step,
                            const std::uint8_t* active) noexcept {
  const int n = num_cars();
  if (substeps < 0) return StepStatus::InvalidAction;
  for (int k = 0; k < n; ++k) {
    if (active && !active[k]) continue;
    if (!std::isfinite(actions[2 * k]) || !std::isfinite(actions[2 * k + 1])) return StepStatus::InvalidAction;
  }
  workers_->run(n, [&](int b, int e) { step_cars(b, e, actions, substeps, full_scan_each_step, active); });
  return StepStatus::Ok;
}

StepStatus Simulator::scan(int car, double* out) noexcept {
  if (car < 0 || car >= num_cars()) return StepStatus::InvalidCar;
  const State& x = cars_[car].vehicle.state();
  lidar_.scan(x[kX], x[kY], x[kYaw], out);
  add_noise(cars_[car], out, lidar_.num_beams());
  return StepStatus::Ok;
}

StepStatus Simulator::scan_beams(int car, const int* beams, int n, double* out) noexcept {
  if (car < 0 || car >= num_cars()) return StepStatus::InvalidCar;
  for (int k = 0; k < n; ++k) {
    if (beams[k] < 0 || beams[k] >= lidar_.num_beams()) return StepStatus::InvalidArgument;
  }
  const State& x = cars_[car].vehicle.state();
  lidar_.scan_beams(x[kX], x[kY], x[kYaw], beams, n, out);
  add_noise(cars_[car], out, n);
  return StepStatus::Ok;
}

void Simulator::observe_cars(int begin, int end, const int* beams, int n, double range_scale, bool clip,
                             float* out) noexcept {
  constexpr int kChunk = 64;  // beams per pass: a stack buffer, no allocation
  double buf[kChunk];
  const double inv = 1.0 / range_scale;
  for (int car = begin; car < end; ++car) {
    const State& x = cars_[car].vehicle.state();
    float* row = out + static_cast<std::size_t>(car) * n;
    for (int k0 = 0; k0 < n; k0 += kChunk) {
      const int m = std::min(kChunk, n - k0);
      lidar_.scan_beams(x[kX], x[kY], x[kYaw], beams + k0, m, buf);
      add_noise(cars_[car], buf, m);
      for (int k = 0; k < m; ++k) {
        double v = buf[k] * inv;
        if (clip) v = std::clamp(v, 0.0, 1.0);
        row[k0 + k] = static_cast<float>(v);
      }
    }
  }
}

StepStatus Simulator::observe(const int* beams, int n, double range_scale, bool clip, float* out) noexcept {
  for (int k = 0; k < n; ++k) {
    if (beams[k] < 0 || beams[k] >= lidar_.num_beams()) return StepStatus::InvalidArgument;
  }
  if (!(range_scale > 0.0) || !std::isfinite(range_scale)) return StepStatus::InvalidArgument;
  workers_->run(num_cars(), [&](int b, int e) { observe_cars(b, e, beams, n, range_scale, clip, out); });
  return StepStatus::Ok;
}

}  // namespace supsafe
