// SPDX-License-Identifier: MIT
#include "empc/offline/scenario.h"

#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "embedded_scenarios.h"

namespace empc::offline {
namespace {

using nlohmann::json;

[[noreturn]] void Fail(const std::string& field, const std::string& why) {
  throw ScenarioError("scenario." + field + ": " + why);
}

void OnlyKeys(const json& j, const std::string& where, const std::set<std::string>& allowed) {
  if (!j.is_object()) Fail(where, "must be an object");
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!allowed.count(it.key()))
      Fail(where.empty() ? it.key() : where + "." + it.key(), "unknown field");
}

const json& Required(const json& j, const std::string& where, const std::string& key) {
  if (!j.contains(key)) Fail(where.empty() ? key : where + "." + key, "missing required field");
  return j.at(key);
}

std::string Path(const std::string& where, const std::string& key) {
  return where.empty() ? key : where + "." + key;
}

double Number(const json& v, const std::string& field) {
  if (!v.is_number()) Fail(field, "must be a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) Fail(field, "must be finite");
  return d;
}

Eigen::VectorXd NumberArray(const json& v, const std::string& field, int size) {
  if (!v.is_array()) Fail(field, "must be an array of " + std::to_string(size) + " numbers");
  if (static_cast<int>(v.size()) != size)
    Fail(field, "must have " + std::to_string(size) + " entries, has " + std::to_string(v.size()));
  Eigen::VectorXd out(size);
  for (int i = 0; i < size; ++i) out(i) = Number(v[i], field + "[" + std::to_string(i) + "]");
  return out;
}

ReferenceSignal ParseReference(const json& j, const std::string& where) {
  OnlyKeys(j, where, {"type", "value", "amplitude", "period", "start", "offset", "times", "values"});
  const json& type = Required(j, where, "type");
  ReferenceSignal r;
  if (type == "constant") {
    r.kind = ReferenceSignal::Kind::kConstant;
    r.value = Number(Required(j, where, "value"), where + ".value");
    for (const char* k : {"amplitude", "period", "start", "offset", "times", "values"})
      if (j.contains(k)) Fail(Path(where, k), "not used by a constant reference");
  } else if (type == "square") {
    r.kind = ReferenceSignal::Kind::kSquare;
    r.amplitude = Number(Required(j, where, "amplitude"), where + ".amplitude");
    r.period = j.contains("period") ? Number(j["period"], where + ".period") : 30.0;
    if (!(r.period > 0)) Fail(where + ".period", "must be > 0");
    r.value = j.contains("offset") ? Number(j["offset"], where + ".offset") : 0.0;
    if (j.contains("value")) Fail(where + ".value", "a square wave takes amplitude/offset");
    if (j.contains("start")) {
      if (j["start"] == "positive") r.start_positive = true;
      else if (j["start"] == "negative") r.start_positive = false;
      else Fail(where + ".start", "must be \"positive\" or \"negative\"");
    }
    for (const char* k : {"times", "values"})
      if (j.contains(k)) Fail(Path(where, k), "not used by a square reference");
  } else if (type == "steps") {
    r.kind = ReferenceSignal::Kind::kSteps;
    for (const char* k : {"value", "amplitude", "period", "start", "offset"})
      if (j.contains(k)) Fail(Path(where, k), "not used by a steps reference");
    const json& times = Required(j, where, "times");
    const json& values = Required(j, where, "values");
    if (!times.is_array() || times.empty()) Fail(where + ".times", "must be a non-empty array");
    const int n = static_cast<int>(times.size());
    const Eigen::VectorXd t = NumberArray(times, where + ".times", n);
    const Eigen::VectorXd v = NumberArray(values, where + ".values", n);
    if (t(0) != 0) Fail(where + ".times[0]", "must be 0");
    for (int i = 1; i < n; ++i)
      if (!(t(i) > t(i - 1))) Fail(where + ".times", "must be strictly increasing");
    r.step_times.assign(t.data(), t.data() + n);
    r.step_values.assign(v.data(), v.data() + n);
    r.value = r.step_values[0];
  } else {
    Fail(where + ".type", "must be \"constant\", \"square\" or \"steps\"");
  }
  return r;
}

int OutputIndex(const json& v, const std::string& field) {
  if (v == "pitch") return 0;
  if (v == "yaw") return 1;
  Fail(field, "must be \"pitch\" or \"yaw\"");
}

}  // namespace

double ReferenceSignal::At(long k, double Ts) const {
  if (kind == Kind::kConstant) return value;
  const double t = static_cast<double>(k) * Ts;  // from the integer k, never accumulated
  if (kind == Kind::kSteps) {
    double v = value;
    // A step at time T applies from the first sample with t >= T (1e-9 s slack
    // for T on a sample instant).
    for (std::size_t i = 0; i < step_times.size() && t >= step_times[i] - 1e-9; ++i) v = step_values[i];
    return v;
  }
  const bool first_half = std::fmod(t, period) < 0.5 * period;
  return value + ((first_half == start_positive) ? amplitude : -amplitude);
}

long Scenario::num_samples() const { return std::lround(duration / mpc.Ts); }

Eigen::Vector2d Scenario::ReferenceAt(long k) const {
  return {reference[0].At(k, mpc.Ts), reference[1].At(k, mpc.Ts)};
}

bool Scenario::has_output_constraints() const {
  return mpc.y_min.array().isFinite().any() || mpc.y_max.array().isFinite().any();
}

Scenario Scenario::WithoutOutputConstraints() const {
  Scenario s = *this;
  s.mpc.y_min.setConstant(-kNoBound);
  s.mpc.y_max.setConstant(kNoBound);
  s.name += "-unconstrained";
  s.mpc.name = s.name;
  return s;
}

Scenario ParseScenario(const std::string& text, const std::string& origin) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    throw ScenarioError("scenario (" + origin + "): not valid JSON: " + e.what());
  }
  try {
    OnlyKeys(j, "", {"name", "description", "linearization", "Ts", "horizon", "duration", "Q",
                     "R", "input_bounds", "output_constraints", "x0", "sigma0", "reference",
                     "plant", "parameter_box"});
    Scenario s;
    s.origin = origin;
    const json& name = Required(j, "", "name");
    if (!name.is_string() || name.get<std::string>().empty()) Fail("name", "must be a non-empty string");
    s.name = name.get<std::string>();
    s.mpc.name = s.name;
    if (j.contains("description")) {
      if (!j["description"].is_string()) Fail("description", "must be a string");
      s.description = j["description"].get<std::string>();
    }
    const json& lin = Required(j, "", "linearization");
    OnlyKeys(lin, "linearization", {"pitch", "yaw"});
    s.mpc.pitch_e = Number(Required(lin, "linearization", "pitch"), "linearization.pitch");
    s.mpc.yaw_e = Number(Required(lin, "linearization", "yaw"), "linearization.yaw");
    s.mpc.Ts = Number(Required(j, "", "Ts"), "Ts");
    if (!(s.mpc.Ts > 0)) Fail("Ts", "must be > 0");
    const json& N = Required(j, "", "horizon");
    if (!N.is_number_integer() || N.get<long>() < 1 || N.get<long>() > 500)
      Fail("horizon", "must be an integer in [1, 500]");
    s.mpc.horizon = N.get<int>();
    s.duration = Number(Required(j, "", "duration"), "duration");
    if (!(s.duration > 0) || s.duration > 1e5) Fail("duration", "must be in (0, 1e5] s");
    s.mpc.Q_diag = NumberArray(Required(j, "", "Q"), "Q", 8);
    for (int i = 0; i < 8; ++i)
      if (s.mpc.Q_diag(i) < 0) Fail("Q[" + std::to_string(i) + "]", "weights must be >= 0");
    s.mpc.R_diag = NumberArray(Required(j, "", "R"), "R", 2);
    for (int i = 0; i < 2; ++i)
      if (!(s.mpc.R_diag(i) > 0)) Fail("R[" + std::to_string(i) + "]", "weights must be > 0");
    const json& ib = Required(j, "", "input_bounds");
    OnlyKeys(ib, "input_bounds", {"min", "max"});
    s.mpc.u_min = NumberArray(Required(ib, "input_bounds", "min"), "input_bounds.min", 2);
    s.mpc.u_max = NumberArray(Required(ib, "input_bounds", "max"), "input_bounds.max", 2);
    if ((s.mpc.u_min.array() >= s.mpc.u_max.array()).any())
      Fail("input_bounds", "min must be below max");
    if (j.contains("output_constraints")) {
      const json& oc = j["output_constraints"];
      if (!oc.is_array()) Fail("output_constraints", "must be an array");
      std::set<int> seen;
      for (std::size_t i = 0; i < oc.size(); ++i) {
        const std::string w = "output_constraints[" + std::to_string(i) + "]";
        OnlyKeys(oc[i], w, {"output", "min", "max", "obstacle"});
        const int out = OutputIndex(Required(oc[i], w, "output"), w + ".output");
        if (!seen.insert(out).second) Fail(w + ".output", "constrained twice");
        const bool has_min = oc[i].contains("min"), has_max = oc[i].contains("max");
        if (!has_min && !has_max) Fail(w, "needs min and/or max");
        if (has_min) s.mpc.y_min(out) = Number(oc[i]["min"], w + ".min");
        if (has_max) s.mpc.y_max(out) = Number(oc[i]["max"], w + ".max");
        if (has_min && has_max && !(s.mpc.y_min(out) < s.mpc.y_max(out)))
          Fail(w, "min must be below max");
        if (oc[i].contains("obstacle")) {
          const double o = Number(oc[i]["obstacle"], w + ".obstacle");
          if (has_min && o <= s.mpc.y_min(out)) s.obstacle_low(out) = o;
          else if (has_max && o >= s.mpc.y_max(out)) s.obstacle_high(out) = o;
          else Fail(w + ".obstacle", "must lie beyond the constraint (below min or above max)");
        }
      }
    }
    const TrmsParameters p;
    const json& x0 = Required(j, "", "x0");
    if (x0 == "rest") s.x0 = RestState(p);
    else s.x0 = NumberArray(x0, "x0", 6);
    s.mpc.sigma0 = NumberArray(Required(j, "", "sigma0"), "sigma0", 2);
    const json& ref = Required(j, "", "reference");
    OnlyKeys(ref, "reference", {"pitch", "yaw"});
    s.reference[0] = ParseReference(Required(ref, "reference", "pitch"), "reference.pitch");
    s.reference[1] = ParseReference(Required(ref, "reference", "yaw"), "reference.yaw");
    if (j.contains("plant")) {
      const json& pl = j["plant"];
      OnlyKeys(pl, "plant", {"coulomb", "rk4_step", "perturbation", "perturbation_seed",
                             "noise_std", "noise_seed"});
      if (pl.contains("coulomb")) {
        if (!pl["coulomb"].is_boolean()) Fail("plant.coulomb", "must be true or false");
        s.plant.coulomb = pl["coulomb"].get<bool>();
      }
      if (pl.contains("rk4_step")) s.plant.rk4_step = Number(pl["rk4_step"], "plant.rk4_step");
      if (!(s.plant.rk4_step > 0) || s.plant.rk4_step > 0.001 + 1e-15)
        Fail("plant.rk4_step", "must be in (0, 0.001] s");
      const double ratio = s.mpc.Ts / s.plant.rk4_step;
      if (std::abs(ratio - std::round(ratio)) > 1e-9)
        Fail("plant.rk4_step", "must divide Ts into an integer number of steps");
      if (pl.contains("perturbation")) {
        s.plant.perturbation = Number(pl["perturbation"], "plant.perturbation");
        if (s.plant.perturbation < 0 || s.plant.perturbation >= 1)
          Fail("plant.perturbation", "must be in [0, 1)");
      }
      auto seed = [&](const char* key, std::uint64_t& out) {
        if (!pl.contains(key)) return;
        if (!pl[key].is_number_unsigned()) Fail(std::string("plant.") + key, "must be a non-negative integer");
        out = pl[key].get<std::uint64_t>();
      };
      seed("perturbation_seed", s.plant.perturbation_seed);
      seed("noise_seed", s.plant.noise_seed);
      if (pl.contains("noise_std")) {
        s.plant.noise_std = NumberArray(pl["noise_std"], "plant.noise_std", 6);
        if ((s.plant.noise_std.array() < 0).any()) Fail("plant.noise_std", "must be >= 0");
      }
    }
    if (j.contains("parameter_box") && !j["parameter_box"].is_null()) {
      const json& pb = j["parameter_box"];
      OnlyKeys(pb, "parameter_box", {"lower", "upper"});
      Eigen::VectorXd lo = NumberArray(Required(pb, "parameter_box", "lower"), "parameter_box.lower", 10);
      Eigen::VectorXd hi = NumberArray(Required(pb, "parameter_box", "upper"), "parameter_box.upper", 10);
      if ((lo.array() > hi.array()).any()) Fail("parameter_box", "lower must not exceed upper");
      s.parameter_box = std::make_pair(lo, hi);
    }
    // Cross-field checks through the MPC spec (names the field).
    if (auto why = s.mpc.Validate(); !why.empty()) throw ScenarioError("scenario." + why);
    const Equilibrium eq = ComputeEquilibrium(p, s.mpc.pitch_e, s.mpc.yaw_e);
    for (int i = 0; i < 2; ++i)
      if (!(s.mpc.u_min(i) < eq.u_e(i) && eq.u_e(i) < s.mpc.u_max(i)))
        Fail("input_bounds", "exclude the equilibrium input u_e[" + std::to_string(i) +
                                 "] = " + std::to_string(eq.u_e(i)) + " V");
    return s;
  } catch (const json::exception& e) {
    throw ScenarioError("scenario (" + origin + "): " + e.what());
  }
}

std::vector<std::string> EmbeddedScenarioNames() {
  std::vector<std::string> names;
  for (const auto& e : embedded::kScenarios) names.emplace_back(e.name);
  return names;
}

std::string EmbeddedScenarioText(const std::string& name) {
  for (const auto& e : embedded::kScenarios)
    if (name == e.name) return e.json;
  throw ScenarioError("unknown scenario '" + name + "'");
}

Scenario LoadScenario(const std::string& name_or_file) {
  for (const auto& e : embedded::kScenarios)
    if (name_or_file == e.name) return ParseScenario(e.json, name_or_file);
  std::ifstream in(name_or_file);
  if (!in)
    throw ScenarioError("cannot open scenario '" + name_or_file +
                        "' (not a file, and not one of the names paper-case1..3)");
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseScenario(ss.str(), name_or_file);
}

}  // namespace empc::offline
