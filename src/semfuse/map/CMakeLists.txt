semfuse_module(map DEPS semfuse::core absl::flat_hash_map absl::hash TBB::tbb)
