// tinygltf (Debian's libtinygltf-dev) with the switches SABiom uses: images are never decoded,
// so no image library is needed. Header-only: src/io/mesh_io.cpp defines TINYGLTF_IMPLEMENTATION
// before including this, every other user gets the declarations only. Internal (not installed).
#pragma once

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wall"
#pragma GCC diagnostic ignored "-Wextra"
#pragma GCC diagnostic ignored "-Wpedantic"
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include <tiny_gltf.h>
#pragma GCC diagnostic pop
