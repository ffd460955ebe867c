#include "quadjoule/control/qp.hpp"
