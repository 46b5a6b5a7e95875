// Small statistics shared across core/.
#pragma once
#include <vector>

namespace facerig {

// The median (upper middle element for an even count), or if_empty for no values.
double median(std::vector<double> v, double if_empty = 0);

}  // namespace facerig
