#pragma once
/// \file
/// The error every rank of a decomposed engine throws when one rank failed inside a
/// collective step (issue 22; docs/notes/mpi.md, "Failing together"): the ranks agree
/// on the failure before each exchange (an error flag reduced over the ranks), so none
/// is left waiting for a partner that has thrown, and all throw this, with the failing
/// rank's own message.

#include <stdexcept>
#include <string>

namespace trackbed::granular_mpi {

/// A rank's exception, seen by every rank. Invariant: 0 <= rank() < the rank count.
class RankFailure : public std::runtime_error {
 public:
  /// `rank`: the (lowest) rank that failed; `what`: the full message.
  RankFailure(int rank, const std::string& what) : std::runtime_error(what), rank_(rank) {}
  /// The rank whose exception this is (the lowest, if several failed at once).
  [[nodiscard]] int rank() const { return rank_; }

 private:
  int rank_;
};

}  // namespace trackbed::granular_mpi
