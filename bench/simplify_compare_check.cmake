# rangeflow-simplify end to end on planes made here: the distance of a mesh to itself is 0 and
# to the same grid shifted by 1 cm is 10 mm everywhere; `whole --ratio 0.25` takes a finely
# tessellated plane to at most 30 % of its faces with no error, and its output lies on the
# input; bad usage exits 2, an unreadable file 1, naming it.
# Usage: cmake -DSIMPLIFY=<rangeflow-simplify> -DWORK_DIR=<scratch dir>
#              -P simplify_compare_check.cmake
file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")

# A square of N x N unit quads (metres), two triangles each, at height Z, as ASCII PLY.
function(write_plane path n z)
    math(EXPR side "${n} + 1")
    math(EXPR vertex_count "${side} * ${side}")
    math(EXPR face_count "2 * ${n} * ${n}")
    set(text "ply\nformat ascii 1.0\nelement vertex ${vertex_count}\nproperty float x\n")
    string(APPEND text "property float y\nproperty float z\nelement face ${face_count}\n")
    string(APPEND text "property list uchar int vertex_indices\nend_header\n")
    math(EXPR last "${n}")
    foreach(j RANGE ${last})
        foreach(i RANGE ${last})
            string(APPEND text "${i} ${j} ${z}\n")
        endforeach()
    endforeach()
    math(EXPR last "${n} - 1")
    foreach(j RANGE ${last})
        foreach(i RANGE ${last})
            math(EXPR a "${j} * ${side} + ${i}")
            math(EXPR b "${a} + 1")
            math(EXPR c "${a} + ${side} + 1")
            math(EXPR d "${a} + ${side}")
            string(APPEND text "3 ${a} ${b} ${c}\n3 ${a} ${c} ${d}\n")
        endforeach()
    endforeach()
    file(WRITE "${path}" "${text}")
endfunction()

function(check_equal what actual expected)
    if(NOT "${actual}" STREQUAL "${expected}")
        message(FATAL_ERROR "${what}: expected '${expected}', got '${actual}'")
    endif()
endfunction()

# Fails unless low <= actual <= high (decimal numbers; if() compares them as numbers).
function(check_between what actual low high)
    if(NOT actual GREATER_EQUAL low OR NOT actual LESS_EQUAL high)
        message(FATAL_ERROR "${what}: expected ${low}..${high}, got '${actual}'")
    endif()
endfunction()

# Runs rangeflow-simplify with the arguments, expects exit 0, leaves the --json output in
# `json` in the caller's scope.
function(run_json)
    execute_process(COMMAND "${SIMPLIFY}" ${ARGN} --json
                    RESULT_VARIABLE code OUTPUT_VARIABLE out ERROR_VARIABLE err)
    check_equal("exit code of '${ARGN}' (stderr: ${err})" "${code}" "0")
    set(json "${out}" PARENT_SCOPE)
endfunction()

write_plane("${WORK_DIR}/plane.ply" 40 0)
write_plane("${WORK_DIR}/plane_up_1cm.ply" 40 0.01)

# A mesh to itself: every vertex and sample on the surface.
run_json(distance --mesh "${WORK_DIR}/plane.ply" --to "${WORK_DIR}/plane.ply" --samples 20000)
string(JSON vertices GET "${json}" vertices count)
check_equal("vertices measured (${json})" "${vertices}" "1681")
string(JSON samples GET "${json}" samples count)
check_equal("samples measured (${json})" "${samples}" "20000")
string(JSON all GET "${json}" all count)
check_equal("points measured (${json})" "${all}" "21681")
foreach(key IN ITEMS mean_mm rms_mm p95_mm max_mm)
    string(JSON value GET "${json}" all ${key})
    check_between("distance to itself, ${key} (${json})" "${value}" 0 0.000001)
endforeach()

# The plane 1 cm above the same grid: 10 mm from everywhere (0.01 is a float in the file).
run_json(distance --mesh "${WORK_DIR}/plane_up_1cm.ply" --to "${WORK_DIR}/plane.ply"
         --samples 20000)
foreach(group IN ITEMS vertices samples all)
    foreach(key IN ITEMS mean_mm rms_mm p95_mm max_mm)
        string(JSON value GET "${json}" ${group} ${key})
        check_between("1 cm shift, ${group} ${key} (${json})" "${value}" 9.999 10.001)
    endforeach()
endforeach()

# The same sequence of samples for the same seed.
run_json(distance --mesh "${WORK_DIR}/plane_up_1cm.ply" --to "${WORK_DIR}/plane.ply"
         --samples 20000)
set(first "${json}")
string(REGEX REPLACE "\"(seconds|peak_rss_mib)\": [0-9.]+" "" first "${first}")
run_json(distance --mesh "${WORK_DIR}/plane_up_1cm.ply" --to "${WORK_DIR}/plane.ply"
         --samples 20000)
string(REGEX REPLACE "\"(seconds|peak_rss_mib)\": [0-9.]+" "" second "${json}")
check_equal("a second run" "${second}" "${first}")

# The whole plane to a quarter of its faces: a plane simplifies without error.
run_json(whole --in "${WORK_DIR}/plane.ply" --ratio 0.25 --out "${WORK_DIR}/whole.ply")
string(JSON input_faces GET "${json}" input_faces)
check_equal("input faces (${json})" "${input_faces}" "3200")
string(JSON target GET "${json}" target_faces)
check_equal("target faces (${json})" "${target}" "800")
string(JSON faces GET "${json}" faces)
check_between("faces after whole --ratio 0.25 (${json})" "${faces}" 1 960)
string(JSON error GET "${json}" error_m)
check_between("achieved error (${json})" "${error}" 0 0.000001)
string(JSON peak GET "${json}" peak_rss_mib)
check_between("peak RSS (${json})" "${peak}" 0.1 1000000)
# Its output: as many faces as reported, only used vertices, on the input plane.
run_json(distance --mesh "${WORK_DIR}/whole.ply" --to "${WORK_DIR}/plane.ply" --samples 20000)
string(JSON written GET "${json}" mesh_faces)
check_equal("faces written (${json})" "${written}" "${faces}")
string(JSON max GET "${json}" all max_mm)
check_between("whole's output to its input, max (${json})" "${max}" 0 0.000001)
file(READ "${WORK_DIR}/whole.ply" head LIMIT 40)
if(NOT head MATCHES "^ply\nformat binary_little_endian 1.0\n")
    message(FATAL_ERROR "whole's output is not a binary little-endian PLY: ${head}")
endif()

# Usage errors exit 2, an unreadable file 1 and names it; each subcommand has its --help.
foreach(case IN ITEMS "whole --in x.ply --out y.ply"
                      "whole --in x.ply --ratio 0 --out y.ply"
                      "whole --in x.ply --ratio 0.5 --out y.ply --bogus"
                      "distance --mesh x.ply"
                      "distance --mesh x.ply --to y.ply --samples -3"
                      "simplify"
                      "")
    separate_arguments(args UNIX_COMMAND "${case}")
    execute_process(COMMAND "${SIMPLIFY}" ${args}
                    RESULT_VARIABLE code OUTPUT_VARIABLE out ERROR_VARIABLE err)
    check_equal("exit code of '${case}' (stderr: ${err})" "${code}" "2")
endforeach()
execute_process(COMMAND "${SIMPLIFY}" distance --mesh "${WORK_DIR}/missing.ply"
                        --to "${WORK_DIR}/plane.ply"
                RESULT_VARIABLE code OUTPUT_VARIABLE out ERROR_VARIABLE err)
check_equal("exit code for a missing mesh" "${code}" "1")
if(NOT err MATCHES "missing.ply")
    message(FATAL_ERROR "the error does not name the file: ${err}")
endif()
file(WRITE "${WORK_DIR}/broken.ply" "ply\nformat ascii 1.0\nelement vertex 1\nend_header\n")
execute_process(COMMAND "${SIMPLIFY}" whole --in "${WORK_DIR}/broken.ply" --ratio 0.5
                        --out "${WORK_DIR}/never.ply"
                RESULT_VARIABLE code OUTPUT_VARIABLE out ERROR_VARIABLE err)
check_equal("exit code for a malformed input" "${code}" "1")
if(NOT err MATCHES "broken.ply")
    message(FATAL_ERROR "the error does not name the file: ${err}")
endif()
if(EXISTS "${WORK_DIR}/never.ply")
    message(FATAL_ERROR "whole wrote an output for a malformed input")
endif()
foreach(sub IN ITEMS whole distance)
    execute_process(COMMAND "${SIMPLIFY}" ${sub} --help
                    RESULT_VARIABLE code OUTPUT_VARIABLE out ERROR_VARIABLE err)
    check_equal("exit code of ${sub} --help" "${code}" "0")
    if(NOT out MATCHES "^usage: rangeflow-simplify ${sub} ")
        message(FATAL_ERROR "${sub} --help prints no usage: ${out}")
    endif()
endforeach()
file(REMOVE_RECURSE "${WORK_DIR}")
message(STATUS "rangeflow-simplify whole and distance ok")
