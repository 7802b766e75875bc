// Failing together: one rank throws inside a collective call (in a migration's rebuild,
// in its local step before or after the reactions' exchange) and every rank throws the
// same RankFailure with that rank's message, instead of waiting for it forever (before,
// the others hung in the next collective; the tests' ctest timeout is what a regression
// would hit). Run on 1, 2 and 3 ranks.
#include <gtest/gtest.h>
#include <mpi.h>

#include <functional>
#include <memory>
#include <stdexcept>
#include <string>

#include "test_pack.hpp"
#include "trackbed/granular_mpi/slab_engine.hpp"

namespace trackbed::granular_mpi {
namespace {

using granular::EngineSettings;

EngineSettings one_thread() {
  EngineSettings s;
  s.threads = 1;
  return s;
}

int world_rank() {
  int r = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &r);
  return r;
}
int world_size() {
  int n = 1;
  MPI_Comm_size(MPI_COMM_WORLD, &n);
  return n;
}

// A plane (the lid of the pack, out of reach of its clumps) that fails on one rank when
// told: its material index is out of range there (what a setup that is not the same on
// every rank gives: the local engine's add_boundary refuses it at the next rebuild), or
// it throws in begin_step or end_step of a given step.
class Sabotaged final : public granular::Boundary {
 public:
  enum class When { Never, Rebuild, BeginStep, EndStep };
  explicit Sabotaged(int rank)
      : lid_("lid", Eigen::Vector3d(0, 0, 0.5), -Eigen::Vector3d::UnitZ(), 0), rank_(rank) {}
  void arm(When when, std::int64_t step = 0) {
    when_ = when;
    step_ = step;
  }

  [[nodiscard]] std::string name() const override { return "lid"; }
  [[nodiscard]] int material() const override { return here(When::Rebuild) ? 99 : lid_.material(); }
  void begin_step(double time, double dt) override {
    ++steps_;
    if (here(When::BeginStep) && steps_ == step_)
      throw std::runtime_error("lid: begin_step sabotaged on purpose");
    lid_.begin_step(time, dt);
  }
  void find_contacts(const granular::SphereView& spheres, double range,
                     std::vector<granular::BoundaryContact>& out) override {
    lid_.find_contacts(spheres, range, out);
  }
  void apply_contact_forces(std::span<const granular::BoundaryContact> contacts,
                            std::span<const Eigen::Vector3d> force) override {
    lid_.apply_contact_forces(contacts, force);
  }
  void end_step(double time, double dt) override {
    if (here(When::EndStep) && steps_ == step_)
      throw std::runtime_error("lid: end_step sabotaged on purpose");
    lid_.end_step(time, dt);
  }
  [[nodiscard]] Eigen::Vector3d force() const override { return lid_.force(); }
  [[nodiscard]] Eigen::Vector3d moment() const override { return lid_.moment(); }

 private:
  [[nodiscard]] bool here(When w) const { return when_ == w && world_rank() == rank_; }
  granular::PlaneWall lid_;
  int rank_;
  When when_ = When::Never;
  std::int64_t step_ = 0, steps_ = 0;
};

// Every rank must throw RankFailure naming the failing rank and carrying its message;
// then the engine refuses to go on, on every rank alike.
void expect_failure_everywhere(SlabEngine& dec, const std::function<void()>& call, int origin,
                               const std::string& message, const std::string& phase) {
  bool threw = false;
  try {
    call();
  } catch (const RankFailure& e) {
    threw = true;
    const std::string what = e.what();
    EXPECT_EQ(e.rank(), origin);
    EXPECT_NE(what.find(message), std::string::npos) << what;
    EXPECT_NE(what.find(phase), std::string::npos) << what;
    EXPECT_NE(what.find("rank " + std::to_string(origin) + " of " + std::to_string(world_size())),
              std::string::npos)
        << what;
  }
  EXPECT_TRUE(threw) << "rank " << world_rank() << " did not throw";
  EXPECT_TRUE(dec.failed());
  EXPECT_THROW(dec.step(1), std::logic_error);
  EXPECT_THROW((void)dec.gather_motion(), std::logic_error);
  // The ranks are still in step: a collective after the failure completes.
  int one = 1, sum = 0;
  MPI_Allreduce(&one, &sum, 1, MPI_INT, MPI_SUM, MPI_COMM_WORLD);
  EXPECT_EQ(sum, world_size());
}

// The last rank refuses the rebuild of a migration (its boundary's material does not
// exist there): before, it threw out of migrate() while the others went on to the next
// step's ghost refresh and waited for it forever.
TEST(RankFailure, AMigrationThatFailsOnOneRankFailsOnEvery) {
  test::PackSpec spec;
  spec.speed = 0.5;
  SlabEngine dec(MPI_COMM_WORLD, one_thread());
  test::build_pack(dec, spec);
  const int origin = world_size() - 1;
  auto lid = std::make_shared<Sabotaged>(origin);
  dec.add_boundary(lid);
  dec.step(20);
  lid->arm(Sabotaged::When::Rebuild);
  expect_failure_everywhere(
      dec, [&] { dec.migrate(); }, origin, "uses material 99", "in the migration after step 20");
}

// The last rank throws inside its local step, before the reactions' exchange (in a
// boundary's begin_step) or after it (in the last boundary's end_step): the others,
// in the exchange or in the step's all-reduce, learn of it there.
TEST(RankFailure, AStepThatFailsOnOneRankBeforeTheReactionExchangeFailsOnEvery) {
  test::PackSpec spec;
  spec.speed = 0.5;
  SlabEngine dec(MPI_COMM_WORLD, one_thread());
  test::build_pack(dec, spec);
  const int origin = world_size() - 1;
  auto lid = std::make_shared<Sabotaged>(origin);
  dec.add_boundary(lid);
  lid->arm(Sabotaged::When::BeginStep, 13);
  expect_failure_everywhere(
      dec, [&] { dec.step(30); }, origin, "begin_step sabotaged on purpose", "in step 13");
}

TEST(RankFailure, AStepThatFailsOnOneRankAfterTheReactionExchangeFailsOnEvery) {
  test::PackSpec spec;
  spec.speed = 0.5;
  SlabEngine dec(MPI_COMM_WORLD, one_thread());
  test::build_pack(dec, spec);
  const int origin = world_size() - 1;
  auto lid = std::make_shared<Sabotaged>(origin);
  dec.add_boundary(lid);
  lid->arm(Sabotaged::When::EndStep, 17);
  expect_failure_everywhere(
      dec, [&] { dec.step(30); }, origin, "end_step sabotaged on purpose", "in step 17");
}

// The first engine's build refused on one rank (the same boundary, armed before the
// first step).
TEST(RankFailure, AFirstBuildThatFailsOnOneRankFailsOnEvery) {
  SlabEngine dec(MPI_COMM_WORLD, one_thread());
  test::build_pack(dec, test::PackSpec{});
  const int origin = world_size() - 1;
  auto lid = std::make_shared<Sabotaged>(origin);
  dec.add_boundary(lid);
  lid->arm(Sabotaged::When::Rebuild);
  expect_failure_everywhere(
      dec, [&] { dec.step(1); }, origin, "uses material 99", "building its first engine");
}

}  // namespace
}  // namespace trackbed::granular_mpi
