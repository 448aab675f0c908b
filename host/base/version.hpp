// Version and commit of this build, for --version and run.json. The build
// system defines both; the fallbacks keep stand-alone compiles working.
#pragma once

#ifndef SPHEROSHEAR_VERSION
#define SPHEROSHEAR_VERSION "0.0.0"
#endif
#ifndef SPHEROSHEAR_GIT_COMMIT
#define SPHEROSHEAR_GIT_COMMIT "unknown"
#endif
