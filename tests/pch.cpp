// The precompiled headers of the test programs (tests/CMakeLists.txt) are built with this file.
