semfuse_module(perception DEPS semfuse::core semfuse::data opencv_core opencv_imgproc opencv_dnn TBB::tbb)
# The projection's batch of approximate angles (selects, a square root) runs as vector loops only
# when floating-point compares may not trap and sqrt need not set errno; neither changes a value.
set_source_files_properties(range_projection.cpp PROPERTIES COMPILE_OPTIONS
                                                            "-fno-math-errno;-fno-trapping-math")

# 3D-MiniNet-tiny at 64x512 (KITTI's camera field of view, models/mininet3d-tiny-fov.yaml): exported
# from the PyTorch state dicts in ../shared/data into build/models (the generated-models root,
# config::generated_models_root()) when Debian's python3-torch, python3-onnx and python3-opencv are
# there; the script checks the rebuilt network against the shipped 64x2048 ONNX and the export in
# OpenCV against torch. Without them (or without the shared data) the step is skipped and that
# manifest reports the missing file with the command that makes it.
set(_mininet_state_dict ${PROJECT_SOURCE_DIR}/../shared/data/mininet3d_tiny_semantickitti/backbone)
set(_mininet_fov_onnx
    ${PROJECT_SOURCE_DIR}/build/models/mininet3d_tiny_semantickitti/3dmininet_tiny_64x512_opset11.onnx)
if(EXISTS ${_mininet_state_dict} AND EXISTS /usr/bin/python3)
  execute_process(COMMAND /usr/bin/python3 -c "import torch, onnx, cv2"
                  RESULT_VARIABLE _mininet_py OUTPUT_QUIET ERROR_QUIET)
  if(_mininet_py EQUAL 0)
    add_custom_command(
      OUTPUT ${_mininet_fov_onnx}
      COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/export_mininet3d.py --width 512
              --data ${PROJECT_SOURCE_DIR}/../shared/data --out ${PROJECT_SOURCE_DIR}/build/models
      DEPENDS ${PROJECT_SOURCE_DIR}/scripts/export_mininet3d.py ${_mininet_state_dict}
      COMMENT "Exporting 3D-MiniNet-tiny at 64x512 (camera field of view) for OpenCV"
      VERBATIM)
    add_custom_target(mininet3d_fov_export DEPENDS ${_mininet_fov_onnx})
    add_dependencies(semfuse_perception mininet3d_fov_export)
  else()
    message(STATUS "3D-MiniNet 64x512 export skipped: /usr/bin/python3 lacks torch, onnx or cv2 "
                   "(apt-get install python3-torch python3-onnx python3-opencv)")
  endif()
endif()
