semfuse_test(test_io
  SOURCES test_taxonomy_yaml.cpp test_ply.cpp test_atomic_file.cpp test_json.cpp
    test_nuscenes.cpp test_sequence_doc.cpp test_plain_folder.cpp
          test_reader_limits.cpp test_looping_source.cpp
  DEPS semfuse::io)
