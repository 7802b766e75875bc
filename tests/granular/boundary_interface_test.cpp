#include "trackbed/granular/boundary.hpp"

#include <gtest/gtest.h>

// The default contact record encodes "touching" as gap <= 0 (overlap = -gap).
TEST(BoundaryContact, DefaultIsAUnitNormalAtZeroGap) {
  trackbed::granular::BoundaryContact c;
  EXPECT_DOUBLE_EQ(c.normal.norm(), 1.0);
  EXPECT_EQ(c.gap, 0.0);
  EXPECT_EQ(c.sphere, -1);
}
