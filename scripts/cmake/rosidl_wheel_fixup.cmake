# Included by CMAKE_PROJECT_INCLUDE when nav_correction_msgs is built against the PyPI ROS 2 Jazzy
# wheels. Why: their exported *__rosidl_generator_py targets name include directories of the
# manylinux image that built them (/opt/python/cp311-cp311/...), which CMake's generate step
# rejects as non-existent. At the end of the configure (deferred) we swap those for this
# interpreter's Python and numpy include directories.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
function(_navc_fix_wheel_includes)
  get_directory_property(_targets DIRECTORY "${CMAKE_SOURCE_DIR}" IMPORTED_TARGETS)
  foreach(_t IN LISTS _targets)
    get_target_property(_inc ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    if(_inc AND "${_inc}" MATCHES "/opt/python/")
      set(_fixed "")
      foreach(_d IN LISTS _inc)
        if(_d MATCHES "^/opt/python/.*/numpy/")
          list(APPEND _fixed ${Python3_NumPy_INCLUDE_DIRS})
        elseif(_d MATCHES "^/opt/python/")
          list(APPEND _fixed ${Python3_INCLUDE_DIRS})
        else()
          list(APPEND _fixed "${_d}")
        endif()
      endforeach()
      list(REMOVE_DUPLICATES _fixed)
      set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
    endif()
  endforeach()
endfunction()
cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL _navc_fix_wheel_includes)
