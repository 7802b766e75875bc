// A driver written outside the trackbed tree, built against the installed
// package (scripts/test builds and runs it to keep the package honest).
#include <trackbed/continuum/mesh.hpp>
#include <trackbed/coupling/version.hpp>
#include <trackbed/granular/boundary.hpp>

#include <cstdio>

int main() {
  trackbed::continuum::Mesh mesh;
  std::printf("custom_driver: linked trackbed %s (%zu faces per hex20)\n", trackbed::version(),
              trackbed::continuum::kHex20FaceNodes.size());
  return mesh.nodes.empty() ? 0 : 1;
}
