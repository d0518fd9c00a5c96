# Fails when a Catch2 test name holds a ';'. CMake splits discovered test names at ';', so such a
# test is registered as two names that match nothing, and ctest passes them without running it.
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
        if(line MATCHES "<SEMICOLON>")
            string(REPLACE "<SEMICOLON>" ";" line "${line}")
            string(APPEND bad "\n  ${binary}: ${line}")
        endif()
    endforeach()
endforeach()
if(bad)
    message(FATAL_ERROR "test names with ';' (ctest would never run them; use ',' or ':'):${bad}")
endif()
