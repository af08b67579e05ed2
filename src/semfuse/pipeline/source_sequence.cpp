#include "semfuse/core/error.hpp"
#include "semfuse/pipeline/source.hpp"

namespace semfuse::pipeline {

std::unique_ptr<Source> make_sequence_folder_source(const std::filesystem::path& dir) {
  fail<InputError>("reading semfuse sequence folders ('{}') is not available in this build yet",
                   dir.string());
}

}  // namespace semfuse::pipeline
