# The 1 kHz loop of examples/export_realtime around the exported UR5e circle controller.
# QPIK_LIBRARY: the folder qpik.export wrote (export_realtime.py passes it).
cmake_minimum_required(VERSION 3.10)
project(export_realtime C CXX)
set(QPIK_LIBRARY "" CACHE PATH "the folder qpik.export wrote")
add_subdirectory(${QPIK_LIBRARY} ur5e_circle)
add_executable(realtime_loop loop.cpp)
set_target_properties(realtime_loop PROPERTIES CXX_STANDARD 11)
target_link_libraries(realtime_loop ur5e_circle)
