// fgdyn's timing harness for Pinocchio (the peer that `fgdyn bench --vs-pinocchio` runs).
//
//   bench_pin [--ff] [--contacts LINK:point,LINK:6d,..] [--reps R] [--target-ms T] MODEL.urdf ..
//
// Per model it times, in ns per call (median over R batches, and the fastest batch):
//   rnea, aba, crba, nle (bias forces), fd_crba_sp (nle + crba + Pinocchio's tree-sparse
//   Cholesky + solve), fd_crba_llt (the same with a dense Eigen LLT), rnea_derivs and aba_derivs
//   (computeRNEADerivatives / computeABADerivatives), and with --contacts constraintDynamics
//   (rigid contacts at the links' frame origins: point = 3 rows in LOCAL_WORLD_ALIGNED axes,
//   6d = 6 rows in LOCAL axes; proximal settings mu = 0, one iteration: the exact KKT solve).
// --ff gives the model Pinocchio's free-flyer root joint. Gravity (0, 0, -9.81).
//
// States: 1024 seeded random (q, v, a, tau), cycled; joint positions drawn within the limits
// clipped to [-3.14, 3.14] (fgdyn bench draws the same range), v in [-2, 2], a in [-5, 5],
// tau in [-20, 20]. Each batch is calibrated to take about T ms (default 40).
//
// Output: a header line naming the columns after '|', then one line per model:
//   NAME NQ NV | median.. [min..] check E
// and with --contacts a line `NAME constraintDynamics (SPEC): M ns median, m min`.
// `check` is |aba − CRBA solve|∞ on one state: a sanity check of the build.
#include <pinocchio/parsers/urdf.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/cholesky.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/algorithm/aba-derivatives.hpp>
#include <pinocchio/algorithm/constrained-dynamics.hpp>
#include <Eigen/Cholesky>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

namespace pin = pinocchio;
using Clock = std::chrono::steady_clock;

namespace {

constexpr int kStates = 1024;  // a power of two: states are cycled with a mask
volatile double g_sink = 0.0;  // keeps every timed result alive

struct Timing {
  double median_ns;
  double min_ns;
};

// Times `call(k)` for k cycling over the states: calibrates a batch size to about `target_ms`,
// then runs `reps` batches and returns the median and the fastest batch, per call.
template <class F>
Timing time_calls(F&& call, int reps, double target_ms) {
  auto batch_ms = [&](long n) {
    const auto t0 = Clock::now();
    for (long i = 0; i < n; ++i) call(static_cast<int>(i & (kStates - 1)));
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  };
  long n = 32;
  double ms = batch_ms(n);
  while (ms < target_ms / 8 && n < (1L << 28)) {
    n *= 4;
    ms = batch_ms(n);
  }
  n = std::max(32L, static_cast<long>(n * target_ms / std::max(ms, 1e-6)));
  std::vector<double> per_call;
  for (int r = 0; r < reps; ++r) per_call.push_back(batch_ms(n) * 1e6 / static_cast<double>(n));
  std::sort(per_call.begin(), per_call.end());
  return {per_call[per_call.size() / 2], per_call.front()};
}

struct States {
  std::vector<Eigen::VectorXd> q, v, a, tau;
};

States random_states(const pin::Model& model) {
  Eigen::VectorXd lo = model.lowerPositionLimit, hi = model.upperPositionLimit;
  for (int i = 0; i < model.nq; ++i) {
    if (!std::isfinite(lo[i]) || lo[i] < -3.14) lo[i] = -3.14;
    if (!std::isfinite(hi[i]) || hi[i] > 3.14) hi[i] = 3.14;
    if (hi[i] <= lo[i]) lo[i] = -1.0, hi[i] = 1.0;
  }
  std::mt19937_64 gen(20261216);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  auto vec = [&](int n, double scale) {
    Eigen::VectorXd x(n);
    for (int i = 0; i < n; ++i) x[i] = scale * unit(gen);
    return x;
  };
  std::srand(11);  // randomConfiguration draws from std::rand
  States s;
  for (int k = 0; k < kStates; ++k) {
    s.q.push_back(pin::randomConfiguration(model, lo, hi));
    s.v.push_back(vec(model.nv, 2.0));
    s.a.push_back(vec(model.nv, 5.0));
    s.tau.push_back(vec(model.nv, 20.0));
  }
  return s;
}

using Constraints = PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(pin::RigidConstraintModel);
using ConstraintDatas = PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(pin::RigidConstraintData);

// "LINK:point,LINK:6d" -> rigid contacts at those links' body frames. Returns false (and says
// why) on an unknown link or kind.
bool parse_contacts(const pin::Model& model, const std::string& spec, Constraints& out) {
  size_t start = 0;
  while (start < spec.size()) {
    size_t end = spec.find(',', start);
    if (end == std::string::npos) end = spec.size();
    const std::string item = spec.substr(start, end - start);
    start = end + 1;
    const size_t colon = item.find(':');
    const std::string link = item.substr(0, colon);
    const std::string kind = colon == std::string::npos ? "point" : item.substr(colon + 1);
    if (kind != "point" && kind != "6d") {
      std::fprintf(stderr, "bench_pin: contact %s: unknown type '%s' (point or 6d)\n", link.c_str(), kind.c_str());
      return false;
    }
    if (!model.existFrame(link, pin::BODY)) {
      std::fprintf(stderr, "bench_pin: contact: no link '%s' in the model\n", link.c_str());
      return false;
    }
    const pin::Frame& frame = model.frames[model.getFrameId(link, pin::BODY)];
    const bool six = kind == "6d";
    out.emplace_back(six ? pin::CONTACT_6D : pin::CONTACT_3D, model, frame.parentJoint, frame.placement,
                     six ? pin::LOCAL : pin::LOCAL_WORLD_ALIGNED);
  }
  return true;
}

int bench_model(const std::string& file, bool free_flyer, const std::string& contacts, int reps, double target_ms) {
  pin::Model model;
  if (free_flyer)
    pin::urdf::buildModel(file, pin::JointModelFreeFlyer(), model);
  else
    pin::urdf::buildModel(file, model);
  model.gravity.linear(Eigen::Vector3d(0.0, 0.0, -9.81));
  pin::Data data(model);
  const States s = random_states(model);
  const int nv = model.nv;

  std::vector<std::pair<const char*, Timing>> rows;
  auto add = [&](const char* name, Timing t) { rows.emplace_back(name, t); };

  add("rnea", time_calls([&](int k) { g_sink = pin::rnea(model, data, s.q[k], s.v[k], s.a[k])[0]; }, reps, target_ms));
  add("aba", time_calls([&](int k) { g_sink = pin::aba(model, data, s.q[k], s.v[k], s.tau[k])[0]; }, reps, target_ms));
  add("crba", time_calls([&](int k) { g_sink = pin::crba(model, data, s.q[k])(0, 0); }, reps, target_ms));
  add("nle", time_calls([&](int k) { g_sink = pin::nonLinearEffects(model, data, s.q[k], s.v[k])[0]; }, reps, target_ms));
  Eigen::VectorXd x(nv);
  auto crba_solve = [&](int k) {
    pin::nonLinearEffects(model, data, s.q[k], s.v[k]);
    pin::crba(model, data, s.q[k]);
    pin::cholesky::decompose(model, data);
    x = s.tau[k] - data.nle;
    pin::cholesky::solve(model, data, x);
  };
  add("fd_crba_sp", time_calls([&](int k) { crba_solve(k); g_sink = x[0]; }, reps, target_ms));
  Eigen::LLT<Eigen::MatrixXd> llt(nv);
  add("fd_crba_llt", time_calls([&](int k) {
        pin::nonLinearEffects(model, data, s.q[k], s.v[k]);
        pin::crba(model, data, s.q[k]);
        data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose().triangularView<Eigen::StrictlyLower>();
        llt.compute(data.M);
        x = llt.solve(s.tau[k] - data.nle);
        g_sink = x[0];
      }, reps, target_ms));
  Eigen::MatrixXd d_q = Eigen::MatrixXd::Zero(nv, nv), d_v = d_q, d_u = d_q;
  add("rnea_derivs", time_calls([&](int k) {
        pin::computeRNEADerivatives(model, data, s.q[k], s.v[k], s.a[k], d_q, d_v, d_u);
        g_sink = d_q(0, 0);
      }, reps, target_ms));
  add("aba_derivs", time_calls([&](int k) {
        pin::computeABADerivatives(model, data, s.q[k], s.v[k], s.tau[k], d_q, d_v, d_u);
        g_sink = d_q(0, 0);
      }, reps, target_ms));

  pin::aba(model, data, s.q[0], s.v[0], s.tau[0]);
  const Eigen::VectorXd qdd_aba = data.ddq;
  crba_solve(0);
  const double check = (qdd_aba - x).cwiseAbs().maxCoeff();

  std::string name = file.substr(file.find_last_of('/') + 1) + (free_flyer ? " (ff)" : "");
  std::printf("%-28s %4d %4d |", name.c_str(), model.nq, nv);
  for (const auto& r : rows) std::printf(" %11.1f", r.second.median_ns);
  std::printf("   [");
  for (size_t i = 0; i < rows.size(); ++i) std::printf(i ? " %.0f" : "%.0f", rows[i].second.min_ns);
  std::printf("]  check %.1e\n", check);

  if (!contacts.empty()) {
    Constraints cms;
    if (!parse_contacts(model, contacts, cms)) return 1;
    ConstraintDatas cds;
    for (const auto& cm : cms) cds.emplace_back(cm);
    pin::initConstraintDynamics(model, data, cms, cds);
    pin::ProximalSettings settings(1e-12, 0.0, 1);
    const bool unactuated_root = model.joints[1].nv() == 6;
    Eigen::VectorXd tau(nv);
    const Timing t = time_calls([&](int k) {
      tau = s.tau[k];
      if (unactuated_root) tau.head<6>().setZero();
      g_sink = pin::constraintDynamics(model, data, s.q[k], s.v[k], tau, cms, cds, settings)[0];
    }, reps, target_ms);
    std::printf("%-28s constraintDynamics (%s): %.1f ns median, %.1f min\n", name.c_str(), contacts.c_str(),
                t.median_ns, t.min_ns);
  }
  std::fflush(stdout);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  bool free_flyer = false;
  int reps = 15;
  double target_ms = 40.0;
  std::string contacts;
  std::vector<std::string> files;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const bool has_value = i + 1 < argc;
    if (arg == "--ff") free_flyer = true;
    else if (arg == "--reps" && has_value) reps = std::max(1, std::atoi(argv[++i]));
    else if ((arg == "--target-ms" || arg == "--target_ms") && has_value) target_ms = std::atof(argv[++i]);
    else if (arg == "--contacts" && has_value) contacts = argv[++i];
    else if (arg.rfind("--", 0) == 0) {
      std::fprintf(stderr, "bench_pin: unknown option %s\n", arg.c_str());
      return 2;
    } else files.push_back(arg);
  }
  if (files.empty()) {
    std::fprintf(stderr, "usage: bench_pin [--ff] [--contacts LINK:point,LINK:6d,..] [--reps R] [--target-ms T] MODEL.urdf ..\n");
    return 2;
  }
  std::printf("%-28s %4s %4s | %11s %11s %11s %11s %11s %11s %11s %11s   (median ns per call over %d batches; fastest batch in [])\n",
              "model", "nq", "nv", "rnea", "aba", "crba", "nle", "fd_crba_sp", "fd_crba_llt", "rnea_derivs", "aba_derivs", reps);
  for (const auto& file : files) {
    try {
      if (int rc = bench_model(file, free_flyer, contacts, reps, target_ms)) return rc;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "bench_pin: %s: %s\n", file.c_str(), e.what());
      return 1;
    }
  }
  return g_sink == 1234.5678 ? 3 : 0;
}
