#include <gtest/gtest.h>
TEST(Placeholder, LayerBuilds) { SUCCEED(); }
