# rangeflow-accuracy --topology end to end: two PLY files that share an edge by identical
# coordinates must weld into one square, reported in the table and in the --json object, and the
# topology flags must be refused without --topology.
# Usage: cmake -DACCURACY=<rangeflow-accuracy> -DWORK_DIR=<scratch dir>
#              -P accuracy_topology_check.cmake
file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")
set(header "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n")
string(APPEND header "property float z\nelement face 1\nproperty list uchar int vertex_indices\n")
string(APPEND header "end_header\n")
# The square 0.5..1 x 0.25..0.75 at z = 0.5 cut along its diagonal into two files; its side
# x = 1 lies on a face of the unit grid.
file(WRITE "${WORK_DIR}/a.ply" "${header}0.5 0.25 0.5\n1 0.25 0.5\n1 0.75 0.5\n3 0 1 2\n")
file(WRITE "${WORK_DIR}/b.ply" "${header}0.5 0.25 0.5\n1 0.75 0.5\n0.5 0.75 0.5\n3 0 1 2\n")

function(check_equal what actual expected)
    if(NOT "${actual}" STREQUAL "${expected}")
        message(FATAL_ERROR "${what}: expected '${expected}', got '${actual}'")
    endif()
endfunction()

execute_process(COMMAND "${ACCURACY}" --topology --mesh "${WORK_DIR}/a.ply" "${WORK_DIR}/b.ply"
                        --grid 0,0,0,1 --min-triangles 3 --min-diameter 1 --json
                RESULT_VARIABLE code OUTPUT_VARIABLE json ERROR_VARIABLE err)
check_equal("exit code of --json (stderr: ${err})" "${code}" "0")
string(JSON mean ERROR_VARIABLE no_mean GET "${json}" mean_mm)
check_equal("accuracy still reported (${json})" "${no_mean}" "NOTFOUND")
foreach(pair IN ITEMS "input_vertices=6" "vertices=4" "faces=2" "edges=5" "boundary_edges=4"
                      "manifold_edges=1" "non_manifold_edges=0" "inconsistently_oriented_edges=0"
                      "duplicate_faces=0" "degenerate_faces=0" "unreferenced_vertices=0"
                      "components=1" "components_below_min_triangles=1"
                      "components_below_min_diameter=1" "boundary_loops=1"
                      "longest_boundary_loop_edges=4" "open_boundary_chains=0"
                      "boundary_edges_on_voxel_faces=1")
    string(REPLACE "=" ";" pair "${pair}")
    list(GET pair 0 key)
    list(GET pair 1 expected)
    string(JSON value ERROR_VARIABLE missing GET "${json}" topology ${key})
    check_equal("topology.${key} in ${json}" "${value}" "${expected}")
endforeach()
string(JSON small GET "${json}" topology components_by_triangles 2-9)
check_equal("topology.components_by_triangles.2-9" "${small}" "1")
string(JSON short GET "${json}" topology boundary_loops_by_edges <=8)
check_equal("topology.boundary_loops_by_edges.<=8" "${short}" "1")

execute_process(COMMAND "${ACCURACY}" --topology --mesh "${WORK_DIR}/a.ply" "${WORK_DIR}/b.ply"
                        --grid 0,0,0,1
                RESULT_VARIABLE code OUTPUT_VARIABLE table ERROR_VARIABLE err)
check_equal("exit code of the table (stderr: ${err})" "${code}" "0")
foreach(line IN ITEMS "vertices +4  welded from 6 in 2 files" "boundary \\(1 face\\) +4"
                      "boundary loops +1" "boundary edges on voxel faces +1")
    if(NOT table MATCHES "${line}")
        message(FATAL_ERROR "the table has no line matching '${line}':\n${table}")
    endif()
endforeach()

execute_process(COMMAND "${ACCURACY}" --mesh "${WORK_DIR}/a.ply" --grid 0,0,0,1
                RESULT_VARIABLE code OUTPUT_VARIABLE out ERROR_VARIABLE err)
check_equal("exit code of --grid without --topology" "${code}" "2")
if(NOT err MATCHES "--grid needs --topology")
    message(FATAL_ERROR "unexpected usage message: ${err}")
endif()

execute_process(COMMAND "${ACCURACY}" --topology --mesh "${WORK_DIR}/missing.ply"
                RESULT_VARIABLE code OUTPUT_VARIABLE out ERROR_VARIABLE err)
check_equal("exit code for a missing mesh" "${code}" "1")
if(NOT err MATCHES "missing.ply")
    message(FATAL_ERROR "the error does not name the file: ${err}")
endif()
file(REMOVE_RECURSE "${WORK_DIR}")
message(STATUS "rangeflow-accuracy --topology ok")
