// placeholder, replaced below
#include "commands.hpp"
namespace semfuse::app {
void add_segment_command(CLI::App& app) { (void)app; }
}  // namespace semfuse::app
