# stereo::nn_train -- `stereo train`: config, data (synthetic generator, dataset scenes, crops,
# augmentation), the trainable-model interface (lac_gwcnet first), the training loop with
# checkpoints / resume / validation / CSV log / PNG curves, and MPI data parallelism (optional).
stereo_add_library(NAME stereo_nn_train ALIAS nn_train
  SOURCES src/config.cc src/data.cc src/trainable.cc src/trainer.cc src/plot.cc src/distributed.cc
  DEPS stereo::core stereo::datasets stereo::nn_models stereo::nn_stages)
# The config is read by stereo::core's strict YAML / JSON reader (a private header there).
target_include_directories(stereo_nn_train PRIVATE ${PROJECT_SOURCE_DIR}/libstereo/src)

option(STEREO_MPI "Data-parallel training across processes with MPI (needs an MPI library)" ON)
if(STEREO_MPI)
  find_package(MPI COMPONENTS CXX QUIET)  # the project enables CXX only; the C API is used
endif()
if(STEREO_MPI AND MPI_CXX_FOUND)
  target_link_libraries(stereo_nn_train PRIVATE MPI::MPI_CXX)
  target_compile_definitions(stereo_nn_train PRIVATE STEREO_HAVE_MPI)
  message(STATUS "stereo train: MPI data parallelism enabled (${MPI_CXX_LIBRARIES})")
  set(STEREO_HAVE_MPI ON CACHE INTERNAL "")
  set(STEREO_MPIEXEC "${MPIEXEC_EXECUTABLE}" CACHE INTERNAL "")
else()
  message(STATUS "stereo train: MPI not found (or STEREO_MPI=OFF): single-process training only; "
                 "install libopenmpi-dev (tools/setup.sh does) for mpirun -np N stereo train")
  set(STEREO_HAVE_MPI OFF CACHE INTERNAL "")
endif()
