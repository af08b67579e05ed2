# The operator viewer's library side: the viewer sink, the state the HTTP front-end (web/server)
# serves, a finished run's folder as such a state, the security rules. No HTTP library here, so
# it builds and is tested without cpp-httplib.
semfuse_module(viewer DEPS semfuse::pipeline semfuse::map semfuse::io semfuse::eval semfuse::core
  yaml-cpp opencv_core opencv_imgcodecs Threads::Threads)
