# GLSL -> SPIR-V at build time; each module becomes a header with a uint32_t array (glslangValidator --vn),
# so nothing is looked up beside the executable at run time.
set(SHADER_SOURCES voxelize.vert voxelize.geom voxelize.frag voxelize_small.comp compact.comp)
set(SHADER_INCLUDES ${CMAKE_CURRENT_SOURCE_DIR}/interface.h ${CMAKE_CURRENT_SOURCE_DIR}/voxelize_common.glsl ${CMAKE_CURRENT_SOURCE_DIR}/voxelize_exact.glsl)
set(SHADER_HEADERS)
set(SHADER_OUT ${CMAKE_CURRENT_BINARY_DIR}/spirv)
file(MAKE_DIRECTORY ${SHADER_OUT})
foreach(src ${SHADER_SOURCES})
    string(REPLACE "." "_" var ${src})
    set(out ${SHADER_OUT}/${var}.h)
    add_custom_command(
        OUTPUT ${out}
        COMMAND ${GLSLANG_VALIDATOR} -V --target-env vulkan1.2 --quiet
                --vn k_${var} --depfile ${out}.d -o ${out} ${CMAKE_CURRENT_SOURCE_DIR}/${src}
        DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${src} ${SHADER_INCLUDES}
        DEPFILE ${out}.d
        COMMENT "glslangValidator ${src}"
        VERBATIM)
    list(APPEND SHADER_HEADERS ${out})
endforeach()
add_custom_target(voxshaders_build DEPENDS ${SHADER_HEADERS})
add_library(voxshaders INTERFACE)
add_dependencies(voxshaders voxshaders_build)
target_include_directories(voxshaders INTERFACE ${CMAKE_CURRENT_BINARY_DIR})
