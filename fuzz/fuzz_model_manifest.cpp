// Fuzz target: model manifests (config::load_model_manifest). The manifest lies in a scratch
// folder that is also the models root, with a model file, a Darknet config and a names file,
// so that manifests naming them get past the file checks.
#include "fuzz_support.hpp"
#include "semfuse/config/model_manifest.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const semfuse::Taxonomy taxonomy = semfuse::io::default_taxonomy();
  using semfuse::fuzz::write_input;
  write_input("models/model.onnx", "onnx");
  write_input("models/model.cfg", "[net]\n");
  write_input("models/names.txt", "person\ncar\n");
  const auto path = write_input("models/manifest.yaml", semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] {
    (void)semfuse::config::load_model_manifest(path, semfuse::fuzz::scratch_dir() / "models",
                                               taxonomy);
  });
  return 0;
}
