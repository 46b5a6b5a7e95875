// A small test mesh, without GoogleTest (the fuzz targets use it too).
#pragma once
#include <random>

#include "core/mesh.h"

namespace facerig::test {

// A small closed-ish triangle mesh: a bumpy grid of n by n vertices, in mm.
inline Mesh grid_mesh(int n = 6, double spacing = 7.5, unsigned seed = 1) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  Mesh m;
  m.V.resize(n * n, 3);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) m.V.row(y * n + x) << x * spacing - 20.123456, y * spacing + 3.5, 80 + 3 * u(rng);
  m.F.resize(2 * (n - 1) * (n - 1), 3);
  int f = 0;
  for (int y = 0; y + 1 < n; ++y)
    for (int x = 0; x + 1 < n; ++x) {
      const int a = y * n + x;
      m.F.row(f++) << a, a + 1, a + n + 1;
      m.F.row(f++) << a, a + n + 1, a + n;
    }
  return m;
}

}  // namespace facerig::test
