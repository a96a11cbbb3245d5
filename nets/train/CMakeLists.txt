# stereo::nn_train -- `stereo train`: config, data (synthetic generator, dataset scenes, crops,
# augmentation), the trainable-model interface (lac_gwcnet, learned_cost), the training loop with
# checkpoints / resume / validation / CSV log / PNG curves, and MPI data parallelism (optional).
stereo_add_library(NAME stereo_nn_train ALIAS nn_train
  SOURCES src/config.cc src/data.cc src/trainable.cc src/learned_cost_trainable.cc src/self_reassembly_trainable.cc src/trainer.cc src/plot.cc src/distributed.cc
  DEPS stereo::core stereo::datasets stereo::nn_models stereo::nn_stages)
# The config is read by stereo::core's strict YAML / JSON reader (a private header there).
target_include_directories(stereo_nn_train PRIVATE ${PROJECT_SOURCE_DIR}/libstereo/src)

option(STEREO_MPI "Data-parallel training across processes with MPI (needs an MPI library)" ON)
if(STEREO_MPI)
  find_package(MPI COMPONENTS CXX QUIET)  # the project enables CXX only; the C API is used
endif()
if(STEREO_MPI AND MPI_CXX_FOUND)
  # Plain paths rather than the MPI::MPI_CXX imported target, so that the installed package needs
  # no find_dependency(MPI) in its config.
  target_include_directories(stereo_nn_train SYSTEM PRIVATE ${MPI_CXX_INCLUDE_DIRS})
  target_link_libraries(stereo_nn_train PRIVATE ${MPI_CXX_LIBRARIES})
  target_compile_definitions(stereo_nn_train PRIVATE STEREO_HAVE_MPI OMPI_SKIP_MPICXX MPICH_SKIP_MPICXX)
  message(STATUS "stereo train: MPI data parallelism enabled (${MPI_CXX_LIBRARIES})")
  set(STEREO_HAVE_MPI ON CACHE INTERNAL "")
  set(STEREO_MPIEXEC "${MPIEXEC_EXECUTABLE}" CACHE INTERNAL "")
else()
  message(STATUS "stereo train: MPI not found (or STEREO_MPI=OFF): single-process training only; "
                 "install libopenmpi-dev (tools/setup.sh does) for mpirun -np N stereo train")
  set(STEREO_HAVE_MPI OFF CACHE INTERNAL "")
endif()
