foreach(t tensor_test grad_check_test ops_grad_test ops_forward_test safetensors_test module_test optim_test golden_test
        op_table_test ops_guided_test tape_memory_test)
  stereo_add_test(nn_${t} SOURCES ${t}.cc LIBS stereo::nn)
endforeach()

# Fast paths of the memory-bound ops and the allocator's footprint rule (reach into nets/src).
foreach(t ops_fast_test ops_fast_elementwise_test buffer_pool_test)
  stereo_add_test(nn_${t} SOURCES ${t}.cc LIBS stereo::nn)
  target_include_directories(nn_${t} PRIVATE ${PROJECT_SOURCE_DIR}/nets/src)
endforeach()

# GANet-deep (nets/models).
foreach(t ganet_deep_test ganet_parity_test)
  stereo_add_test(nn_${t} SOURCES ${t}.cc LIBS stereo::nn_models)
endforeach()
