#include "quadjoule/tune/mpi_evaluator.hpp"

#include <mpi.h>

#include <algorithm>
#include <thread>
#include <vector>

namespace quadjoule {

namespace {
constexpr int kSettingsLength = 37;  // 36 settings, then the scenario count
constexpr int kScoreLength = 7;

std::array<double, kSettingsLength> pack(const ControllerSettings& s) {
  std::array<double, kSettingsLength> a{};
  int i = 0;
  a[i++] = s.Ts;
  a[i++] = s.outer_every;
  a[i++] = s.horizon;
  for (const Vec3* v : {&s.Q, &s.S, &s.R, &s.pole1, &s.pole2})
    for (int k = 0; k < 3; ++k) a[i++] = (*v)(k);
  for (bool b : {s.accel_feedforward, s.preview, s.plan_feedforward, s.schedule_on_attitude, s.lag_compensation, s.warm_start})
    a[i++] = b ? 1.0 : 0.0;
  a[i++] = s.actuator_time_constant;
  a[i++] = s.du_max;
  a[i++] = s.qp_max_iterations;
  a[i++] = s.recovery.enabled ? 1.0 : 0.0;  // the other recovery settings are the defaults on every rank
  a[i++] = s.disturbance_observer_time;
  a[i++] = s.thrust_headroom;
  a[i++] = s.offset_rate_max;
  a[i++] = s.offset_rate_growth;
  a[i++] = s.offset_rate_hover_max;
  a[i++] = s.hover_tilt_limit;
  a[i++] = s.hover_jerk_max;
  a[i++] = s.plan_jerk_max;
  static_assert(36 < kSettingsLength);
  return a;  // the last slot carries the scenario count
}

ControllerSettings unpack(const std::array<double, kSettingsLength>& a) {
  ControllerSettings s = default_preset();
  s.name = "tuned";
  int i = 0;
  s.Ts = a[i++];
  s.outer_every = static_cast<int>(a[i++]);
  s.horizon = static_cast<int>(a[i++]);
  for (Vec3* v : {&s.Q, &s.S, &s.R, &s.pole1, &s.pole2})
    for (int k = 0; k < 3; ++k) (*v)(k) = a[i++];
  for (bool* b : {&s.accel_feedforward, &s.preview, &s.plan_feedforward, &s.schedule_on_attitude, &s.lag_compensation, &s.warm_start})
    *b = a[i++] != 0.0;
  s.actuator_time_constant = a[i++];
  s.du_max = a[i++];
  s.qp_max_iterations = static_cast<int>(a[i++]);
  s.recovery.enabled = a[i++] != 0.0;
  s.disturbance_observer_time = a[i++];
  s.thrust_headroom = a[i++];
  s.offset_rate_max = a[i++];
  s.offset_rate_growth = a[i++];
  s.offset_rate_hover_max = a[i++];
  s.hover_tilt_limit = a[i++];
  s.hover_jerk_max = a[i++];
  s.plan_jerk_max = a[i++];
  return s;
}

// Scores this rank's share into slots of `buf` (zeros elsewhere), then sums over the ranks.
std::vector<ScenarioScore> evaluate_share(const Params& params, const std::vector<TuneScenario>& all, int threads,
                                          const ControllerSettings& s, std::size_t count, int rank, int size) {
  const std::vector<TuneScenario> scenarios(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(std::min(count, all.size())));
  std::vector<TuneScenario> mine;
  std::vector<std::size_t> index;
  for (std::size_t i = 0; i < scenarios.size(); ++i)
    if (static_cast<int>(i % size) == rank) {
      mine.push_back(scenarios[i]);
      index.push_back(i);
    }
  std::vector<double> local(scenarios.size() * kScoreLength, 0.0), total(local.size(), 0.0);
  if (!mine.empty()) {
    const auto scores = thread_evaluator(params, mine, threads)(s, mine.size());
    for (std::size_t j = 0; j < scores.size(); ++j) {
      double* slot = local.data() + index[j] * kScoreLength;
      const ScenarioScore& c = scores[j];
      slot[0] = c.score; slot[1] = c.rms; slot[2] = c.max; slot[3] = c.completion_excess;
      slot[4] = c.energy_ratio; slot[5] = c.saturation; slot[6] = c.failed ? 1.0 : 0.0;
    }
  }
  MPI_Allreduce(local.data(), total.data(), static_cast<int>(local.size()), MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  std::vector<ScenarioScore> out(scenarios.size());
  for (std::size_t i = 0; i < scenarios.size(); ++i) {
    const double* slot = total.data() + i * kScoreLength;
    out[i] = {scenarios[i].name, slot[0], slot[1], slot[2], slot[3], slot[4], slot[5], slot[6] != 0.0};
  }
  return out;
}
}  // namespace

MpiSession::MpiSession() {
  int initialised = 0;
  MPI_Initialized(&initialised);
  if (!initialised) {
    MPI_Init(nullptr, nullptr);
    owns_ = true;
  }
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
}

MpiSession::~MpiSession() {
  if (is_root()) stop_workers();
  if (owns_) MPI_Finalize();
}

ScenarioEvaluator MpiSession::evaluator(const Params& params, const std::vector<TuneScenario>& scenarios, int threads) {
  return [this, params, &scenarios, threads](const ControllerSettings& s, std::size_t count) {
    int command = 1;
    MPI_Bcast(&command, 1, MPI_INT, 0, MPI_COMM_WORLD);
    auto a = pack(s);
    a[kSettingsLength - 1] = static_cast<double>(std::min(count, scenarios.size()));
    MPI_Bcast(a.data(), kSettingsLength, MPI_DOUBLE, 0, MPI_COMM_WORLD);
    // Evaluate what the workers see, so rank 0 and the workers run identical settings.
    return evaluate_share(params, scenarios, threads, unpack(a), static_cast<std::size_t>(a[kSettingsLength - 1]), rank_, size_);
  };
}

void MpiSession::serve(const Params& params, const std::vector<TuneScenario>& scenarios, int threads) {
  for (;;) {
    int command = 0;
    MPI_Bcast(&command, 1, MPI_INT, 0, MPI_COMM_WORLD);
    if (command == 0) return;
    std::array<double, kSettingsLength> a{};
    MPI_Bcast(a.data(), kSettingsLength, MPI_DOUBLE, 0, MPI_COMM_WORLD);
    evaluate_share(params, scenarios, threads, unpack(a), static_cast<std::size_t>(a[kSettingsLength - 1]), rank_, size_);
  }
}

McResult MpiSession::monte_carlo(const Params& params, const ControllerSettings& controller, const ReferenceTrajectory& plan,
                                 double energy_plan, McSettings settings, const std::function<void(int, int)>& progress,
                                 const std::atomic<bool>& stop) {
  stopped_ = true;  // no serve() loop to end
  settings.rank = rank_;
  settings.ranks = size_;
  // Each run as 20 doubles: what the table and the summary read. This rank's runs go straight into them.
  constexpr int kRunLength = 20;
  std::vector<double> local;
  const std::function<void(const McRun&)> on_run = std::move(settings.on_run);
  const bool keep_runs = settings.keep_runs;
  settings.keep_runs = false;
  settings.on_run = [&local](const McRun& r) {
    const TrackMetrics& m = r.metrics;
    for (const double v : {double(r.index), double(r.seed), r.wind_direction, m.completion_time, m.flight_time, m.rms_pos_err,
                           m.max_pos_err, m.energy, m.saturation_fraction, double(m.qp_failures), m.diverged ? 1.0 : 0.0,
                           m.estimation.used ? 1.0 : 0.0, m.estimation.rms_position_error, m.estimation.nis_mean,
                           double(m.recovery_entries), m.recovery_time, m.max_deviation, m.max_deviation_time, m.deviation_limit,
                           m.wind_peak})
      local.push_back(v);
  };
  McResult mine = quadjoule::monte_carlo(params, controller, plan, energy_plan, settings,
                                         progress ? std::function<void(int, int)>([&](int done, int total) {
                                           progress(done * size_, total * size_);  // this rank's share, scaled
                                         }) : std::function<void(int, int)>(), stop);
  int n = static_cast<int>(local.size());
  std::vector<int> counts(static_cast<std::size_t>(size_)), offsets(static_cast<std::size_t>(size_));
  MPI_Gather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
  std::vector<double> all;
  if (is_root()) {
    int total = 0;
    for (int r = 0; r < size_; ++r) {
      offsets[static_cast<std::size_t>(r)] = total;
      total += counts[static_cast<std::size_t>(r)];
    }
    all.resize(static_cast<std::size_t>(total));
  }
  MPI_Gatherv(local.data(), n, MPI_DOUBLE, all.data(), counts.data(), offsets.data(), MPI_DOUBLE, 0, MPI_COMM_WORLD);
  local = std::vector<double>();
  double wall = mine.wall_time, wall_max = wall;
  MPI_Reduce(&wall, &wall_max, 1, MPI_DOUBLE, MPI_MAX, 0, MPI_COMM_WORLD);
  if (!is_root()) return mine;
  // In run order, one run at a time: into the tally, the caller's on_run and (if kept) the runs.
  std::vector<std::size_t> order;
  for (std::size_t k = 0; k + kRunLength <= all.size(); k += kRunLength) order.push_back(k);
  std::sort(order.begin(), order.end(), [&all](std::size_t x, std::size_t y) { return all[x] < all[y]; });
  McResult res;
  res.wall_time = wall_max;
  for (const std::size_t k : order) {
    const double* a = &all[k];
    McRun r;
    r.index = static_cast<int>(a[0]);
    r.seed = static_cast<unsigned long>(a[1]);
    r.wind_direction = a[2];
    TrackMetrics& m = r.metrics;
    m.completion_time = a[3];
    m.flight_time = a[4];
    m.rms_pos_err = a[5];
    m.max_pos_err = a[6];
    m.energy = a[7];
    m.saturation_fraction = a[8];
    m.qp_failures = static_cast<long>(a[9]);
    m.diverged = a[10] != 0.0;
    m.estimation.used = a[11] != 0.0;
    m.estimation.rms_position_error = a[12];
    m.estimation.nis_mean = a[13];
    m.recovery_entries = static_cast<int>(a[14]);
    m.max_deviation = a[16];
    m.max_deviation_time = a[17];
    m.deviation_limit = a[18];
    m.wind_peak = a[19];
    m.recovery_time = a[15];
    res.record(r, on_run, keep_runs);
  }
  return res;
}

void MpiSession::stop_workers() {
  if (stopped_ || size_ == 1) return;
  stopped_ = true;
  int command = 0;
  MPI_Bcast(&command, 1, MPI_INT, 0, MPI_COMM_WORLD);
}

}  // namespace quadjoule
