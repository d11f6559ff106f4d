// Fuzz target: the model file (calib/model_io.h, docs/model-file.md); what reads must be a valid
// camera that unprojects the image centre without crashing.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "calib/model_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  raycal::GenericCamera camera;
  raycal::ModelProvenance provenance;
  std::string error;
  if (!raycal::ModelFromJson(text, &camera, &provenance, &error)) {
    if (error.empty()) std::abort();
    return 0;
  }
  if (!camera.IsValid(&error)) std::abort();
  raycal::Ray ray;
  (void)camera.Unproject({camera.width / 2.0, camera.height / 2.0}, &ray);
  (void)camera.Unproject({-0.5, -0.5}, &ray);
  return 0;
}
