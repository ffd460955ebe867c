#include <gtest/gtest.h>
TEST(Qp, Placeholder) { SUCCEED(); }
