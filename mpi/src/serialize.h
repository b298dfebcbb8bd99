// SPDX-License-Identifier: MIT
#pragma once
// Boost.Serialization of the mp-QP solver's types (messages and checkpoints).
// Matrices are stored as rows, cols and the column-major coefficients (an
// array, so Boost.MPI packs it as one block of doubles).

#include <boost/serialization/array_wrapper.hpp>
#include <boost/serialization/string.hpp>
#include <boost/serialization/vector.hpp>

#include <Eigen/Core>

#include "empc/offline/mpqp.h"
#include "mpqp_internal.h"

namespace boost::serialization {

template <class Ar, int R, int C>
void save(Ar& ar, const Eigen::Matrix<double, R, C>& m, unsigned) {
  const long long rows = m.rows(), cols = m.cols();
  ar << rows << cols;
  if (m.size() > 0) ar << make_array(m.data(), static_cast<std::size_t>(m.size()));
}

template <class Ar, int R, int C>
void load(Ar& ar, Eigen::Matrix<double, R, C>& m, unsigned) {
  long long rows = 0, cols = 0;
  ar >> rows >> cols;
  // Bounds before allocating: a corrupt archive must not ask for terabytes.
  if (rows < 0 || cols < 0 || (R != Eigen::Dynamic && rows != R) || (C != Eigen::Dynamic && cols != C) ||
      (rows > 0 && cols > (1ll << 31) / rows))
    throw std::runtime_error("archive: bad matrix size");
  m.resize(rows, cols);
  if (m.size() > 0) ar >> make_array(m.data(), static_cast<std::size_t>(m.size()));
}

template <class Ar, int R, int C>
void serialize(Ar& ar, Eigen::Matrix<double, R, C>& m, unsigned v) {
  split_free(ar, m, v);
}

template <class Ar>
void serialize(Ar& ar, empc::offline::internal::Step& s, unsigned) {
  ar & s.point & s.normal & s.eps & s.room & s.row;
}

template <class Ar>
void serialize(Ar& ar, empc::offline::internal::RegionS& r, unsigned) {
  ar & r.W & r.G & r.h & r.kind & r.xc & r.radius & r.steps & r.K & r.KL & r.k & r.kl;
}

template <class Ar>
void serialize(Ar& ar, empc::offline::internal::RegionResult& r, unsigned) {
  ar & r.done & r.ok & r.reduced & r.final_W & r.region;
}

template <class Ar>
void serialize(Ar& ar, empc::offline::internal::Task& t, unsigned) {
  ar & t.s & t.parent & t.attempt & t.step;
}

template <class Ar>
void serialize(Ar& ar, empc::offline::MpqpSummary& s, unsigned) {
  ar & s.regions & s.seconds & s.complete & s.stop_reason & s.frontier_left & s.qp_solves & s.lp_solves;
  ar & s.peak_bytes & s.threads_used & s.region_bytes & s.peak_rss_bytes & s.levels & s.lower_dimensional;
  ar & s.infeasible_steps & s.unresolved_steps & s.exhausted & s.facets & s.lp_redundant & s.ray_facets;
  ar & s.facet_centres & s.thin_facets & s.natural_neighbours & s.inconsistent_regions;
}

template <class Ar>
void serialize(Ar& ar, empc::offline::MpqpProblem& p, unsigned) {
  ar & p.H & p.F & p.A & p.B & p.T & p.f & p.b & p.theta_lb & p.theta_ub & p.t;
}

// The options that shape the result (budgets, threads and progress do not).
template <class Ar>
void serialize(Ar& ar, empc::offline::MpqpOptions& o, unsigned) {
  ar & o.seeds & o.min_radius & o.redundancy_tolerance & o.step_size & o.zero_tolerance & o.max_step_retries;
}

}  // namespace boost::serialization
