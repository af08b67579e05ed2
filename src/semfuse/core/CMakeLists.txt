semfuse_module(core DEPS Eigen3::Eigen fmt::fmt)
