// The project's version as `git describe --tags --always --dirty` gave it when
// the program was built ("unknown" when built outside a git checkout, as in
// the docker image). Generated at every build by common/version.cmake.
#pragma once

namespace cas {

const char* version();

}  // namespace cas
