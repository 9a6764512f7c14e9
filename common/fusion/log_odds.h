// Bayesian log-odds confidence (paper eq. (6)): a batch's (or map line's) confidence is the
// sum of log(c / (1 - c)) over its observations, c clamped away from 0 and 1.
#pragma once

#include <algorithm>
#include <cmath>

namespace lessmap {

constexpr double kMinObservationProbability = 0.05;
constexpr double kMaxObservationProbability = 0.95;

inline double LogOdds(double p) {
  p = std::clamp(p, kMinObservationProbability, kMaxObservationProbability);
  return std::log(p / (1.0 - p));
}
inline double ProbabilityFromLogOdds(double l) { return 1.0 / (1.0 + std::exp(-l)); }

}  // namespace lessmap
