// Template library: generation, save/load round trip, engine conversion (issue 5 item 5).
#include "trackbed/granular/template_library.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

using namespace trackbed::granular;

namespace {
std::string temp_path(const char* name) {
  return (std::filesystem::temp_directory_path() / name).string();
}
}  // namespace

TEST(TemplateLibrary, SaveLoadRoundTripIsExact) {
  const TemplateLibrary lib = generate_template_library(
      6, SieveGradation::en13450_31_5_50(), ShapeStatistics{}, ClumpGenerationParams{}, 77);
  const std::string path = temp_path("trackbed_clump_library_test.txt");
  lib.save(path);
  const TemplateLibrary back = TemplateLibrary::load(path);
  std::remove(path.c_str());
  ASSERT_EQ(back.shapes.size(), lib.shapes.size());
  for (std::size_t k = 0; k < lib.shapes.size(); ++k) {
    const auto& a = lib.shapes[k];
    const auto& b = back.shapes[k];
    EXPECT_EQ(a.centre, b.centre);
    EXPECT_EQ(a.radius, b.radius);
    EXPECT_EQ(a.volume, b.volume);
    EXPECT_EQ(a.inertia_per_density, b.inertia_per_density);
    EXPECT_EQ(a.sieve_size, b.sieve_size);
    EXPECT_EQ(a.quality.volume_ratio, b.quality.volume_ratio);
    EXPECT_EQ(a.quality.dims, b.quality.dims);
    EXPECT_NEAR(a.polyhedron.volume(), b.polyhedron.volume(), 1e-12 * a.polyhedron.volume());
  }
}

// Regression (issue 18): save() wrote in place and checked nothing at close,
// so a full disk left a torn library that a later run read as the cache. Now
// a failed write (the temporary is a link to /dev/full) throws naming the
// file and the cause, keeps the earlier library as it was, and leaves no
// temporary file.
TEST(TemplateLibrary, FailedSaveKeepsTheEarlierFile) {
  const TemplateLibrary lib = generate_template_library(
      3, SieveGradation::en13450_31_5_50(), ShapeStatistics{}, ClumpGenerationParams{}, 5);
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / "trackbed_template_full_disk";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "library.txt").string();
  lib.save(path);
  const auto size = std::filesystem::file_size(path);
  std::filesystem::create_symlink("/dev/full", path + ".tmp");
  try {
    lib.save(path);
    FAIL() << "a save to a full disk succeeded";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path + ".tmp"), std::string::npos) << what;
    EXPECT_NE(what.find("No space left on device"), std::string::npos) << what;
  }
  EXPECT_EQ(std::filesystem::file_size(path), size);
  EXPECT_EQ(TemplateLibrary::load(path).shapes.size(), lib.shapes.size());
  EXPECT_FALSE(std::filesystem::exists(std::filesystem::symlink_status(path + ".tmp")));
  std::filesystem::remove_all(dir);
}

TEST(TemplateLibrary, SameForAnyThreadCount) {
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  const TemplateLibrary a = generate_template_library(
      4, SieveGradation::en13450_31_5_50(), ShapeStatistics{}, ClumpGenerationParams{}, 5);
  omp_set_num_threads(2);
  const TemplateLibrary b = generate_template_library(
      4, SieveGradation::en13450_31_5_50(), ShapeStatistics{}, ClumpGenerationParams{}, 5);
  omp_set_num_threads(saved);
  for (std::size_t k = 0; k < a.shapes.size(); ++k) {
    EXPECT_EQ(a.shapes[k].centre, b.shapes[k].centre);
    EXPECT_EQ(a.shapes[k].volume, b.shapes[k].volume);
  }
}

TEST(TemplateLibrary, LoadRejectsBadFiles) {
  const std::string path = temp_path("trackbed_clump_library_bad.txt");
  { std::ofstream(path) << "trackbed-clump-library 99\nshapes 0\n"; }
  try {
    (void)TemplateLibrary::load(path);
    FAIL() << "version 99 accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("version"), std::string::npos);
  }
  { std::ofstream(path) << "trackbed-clump-library 1\nshapes 1\nshape 1 0.04 x\n"; }
  EXPECT_THROW((void)TemplateLibrary::load(path), std::runtime_error);
  std::remove(path.c_str());
  EXPECT_THROW((void)TemplateLibrary::load(temp_path("no_such_trackbed_library.txt")),
               std::runtime_error);
}

TEST(TemplateLibrary, ConvertsToEngineTemplate) {
  const TemplateLibrary lib = generate_template_library(
      1, SieveGradation::en13450_31_5_50(), ShapeStatistics{}, ClumpGenerationParams{}, 8);
  const ClumpShape& s = lib.shapes[0];
  const ClumpTemplate t = to_clump_template(s, 2545.0, 0);
  EXPECT_NO_THROW(t.validate());
  EXPECT_DOUBLE_EQ(t.mass, 2545.0 * s.volume);
  EXPECT_DOUBLE_EQ(t.principal_moments.z(), 2545.0 * s.inertia_per_density.z());
  EXPECT_EQ(t.size(), s.radius.size());
  // Plausible ballast: a stone of a 22.4-63 mm grading weighs 10 g to 400 g.
  EXPECT_GT(t.mass, 0.01);
  EXPECT_LT(t.mass, 0.4);
}
