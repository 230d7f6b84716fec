# shaders/: GLSL compiled to SPIR-V at build time and embedded as C arrays (build/shaders/*.spv.h).
find_program(GLSLANG_VALIDATOR glslangValidator REQUIRED)
set(HVS_SHADER_OUT ${CMAKE_CURRENT_BINARY_DIR}/include/shaders)
file(MAKE_DIRECTORY ${HVS_SHADER_OUT})
file(GLOB HVS_SHADER_INCLUDES ${CMAKE_CURRENT_SOURCE_DIR}/*.glsl)
set(HVS_SHADER_HEADERS)
foreach(src raster.vert raster.frag evidence.comp sites.comp compose.comp)
  string(REPLACE "." "_" var ${src})
  set(out ${HVS_SHADER_OUT}/${src}.spv.h)
  add_custom_command(OUTPUT ${out}
    COMMAND ${GLSLANG_VALIDATOR} -V --target-env vulkan1.1 --quiet --vn hvs_${var}
            -I${CMAKE_CURRENT_SOURCE_DIR} -o ${out} ${CMAKE_CURRENT_SOURCE_DIR}/${src}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${src} ${HVS_SHADER_INCLUDES}
    COMMENT "glslang: ${src}")
  list(APPEND HVS_SHADER_HEADERS ${out})
endforeach()
# The scoring variant of the fragment shader (depth + hsv only).
set(out ${HVS_SHADER_OUT}/raster_score.frag.spv.h)
add_custom_command(OUTPUT ${out}
  COMMAND ${GLSLANG_VALIDATOR} -V --target-env vulkan1.1 --quiet --vn hvs_raster_score_frag -DSCORE_ONLY
          -I${CMAKE_CURRENT_SOURCE_DIR} -o ${out} ${CMAKE_CURRENT_SOURCE_DIR}/raster.frag
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/raster.frag ${HVS_SHADER_INCLUDES}
  COMMENT "glslang: raster.frag (SCORE_ONLY)")
list(APPEND HVS_SHADER_HEADERS ${out})
add_custom_target(hvs_shaders_gen DEPENDS ${HVS_SHADER_HEADERS})
add_library(hvs_shaders INTERFACE)
add_dependencies(hvs_shaders hvs_shaders_gen)
target_include_directories(hvs_shaders INTERFACE ${CMAKE_CURRENT_BINARY_DIR}/include)
add_library(hvs::shaders ALIAS hvs_shaders)
