# Fails when a Catch2 test name holds a ';', '[' or ']'. CMake splits discovered test names at ';',
# so such a test is registered as two names that match nothing, and ctest passes them without
# running it; and CMake lists treat brackets as grouping, so an unbalanced one ("(0, 1]") merges
# every later name into one test that runs nothing (seen: 325 operator tests vanished from ctest).
# Usage: cmake -DBINARIES="a;b" -P test_names_check.cmake   (BINARIES joined with '|')
string(REPLACE "|" ";" binaries "${BINARIES}")
set(bad "")
foreach(binary IN LISTS binaries)
    execute_process(COMMAND ${binary} --list-test-names-only
                    OUTPUT_VARIABLE names RESULT_VARIABLE code)
    # Catch2 v2 returns the number of tests listed, so the code is not an error signal here.
    string(REPLACE "\n" "|" lines "${names}")
    string(REPLACE ";" "<SEMICOLON>" lines "${lines}")
    string(REPLACE "|" ";" lines "${lines}")
    foreach(line IN LISTS lines)
        if(line MATCHES "<SEMICOLON>" OR line MATCHES "[][]")
            string(REPLACE "<SEMICOLON>" ";" line "${line}")
            string(APPEND bad "\n  ${binary}: ${line}")
        endif()
    endforeach()
endforeach()
if(bad)
    message(FATAL_ERROR "test names with ';', '[' or ']' (ctest would never run them; use ',', "
                        "':' or '0..1'):${bad}")
endif()
