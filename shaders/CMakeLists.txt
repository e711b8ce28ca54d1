# GLSL -> SPIR-V at build time; each module becomes a header with a uint32_t array (glslangValidator --vn),
# so nothing is looked up beside the executable at run time.
set(SHADER_INCLUDES ${CMAKE_CURRENT_SOURCE_DIR}/interface.h ${CMAKE_CURRENT_SOURCE_DIR}/voxelize_common.glsl
                    ${CMAKE_CURRENT_SOURCE_DIR}/voxelize_exact.glsl ${CMAKE_CURRENT_SOURCE_DIR}/attributes.glsl)
set(SHADER_HEADERS)
set(SHADER_OUT ${CMAKE_CURRENT_BINARY_DIR}/spirv)
file(MAKE_DIRECTORY ${SHADER_OUT})
# voxshader(SOURCE VARIABLE [DEFINES...]): SOURCE compiled with -DDEFINES into spirv/VARIABLE.h as k_VARIABLE.
function(voxshader src var)
    set(out ${SHADER_OUT}/${var}.h)
    set(defines)
    foreach(d ${ARGN})
        list(APPEND defines -D${d})
    endforeach()
    add_custom_command(
        OUTPUT ${out}
        COMMAND ${GLSLANG_VALIDATOR} -V --target-env vulkan1.2 --quiet ${defines}
                --vn k_${var} --depfile ${out}.d -o ${out} ${CMAKE_CURRENT_SOURCE_DIR}/${src}
        DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${src} ${SHADER_INCLUDES}
        DEPFILE ${out}.d
        COMMENT "glslangValidator ${src} ${ARGN}"
        VERBATIM)
    set(SHADER_HEADERS ${SHADER_HEADERS} ${out} PARENT_SCOPE)
endfunction()
foreach(src voxelize.vert voxelize.geom voxelize.frag voxelize_small.comp compact.comp attributes.comp
        attributes_finish.comp distance.comp distance_pack.comp)
    string(REPLACE "." "_" var ${src})
    voxshader(${src} ${var})
endforeach()
add_custom_target(voxshaders_build DEPENDS ${SHADER_HEADERS})
add_library(voxshaders INTERFACE)
add_dependencies(voxshaders voxshaders_build)
target_include_directories(voxshaders INTERFACE ${CMAKE_CURRENT_BINARY_DIR})
