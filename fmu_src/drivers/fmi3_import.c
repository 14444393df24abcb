/* Portable: LoadLibrary/GetProcAddress on Windows, dlopen/dlsym elsewhere. */
#if defined(_WIN32)
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1
#endif
#include <windows.h>
#else
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#endif
#include <stdio.h>
#include <string.h>
#include "fmi3_import.h"

/* ISO C has no conversion from void* (or FARPROC) to a function pointer
   type of ours; copying the bytes is the portable way to take the result. */
static int resolve(void *library, const char *name, void *function_pointer, size_t size,
                   char *error, size_t error_size)
{
#if defined(_WIN32)
    FARPROC symbol = GetProcAddress((HMODULE)library, name);
#else
    void *symbol = dlsym(library, name);
#endif
    if (!symbol || size != sizeof(symbol)) {
        snprintf(error, error_size, "the binary does not export %s", name);
        return -1;
    }
    memcpy(function_pointer, &symbol, size);
    return 0;
}

#define RESOLVE(field, name)                                                               \
    if (resolve(api->library, name, &api->field, sizeof(api->field), error, error_size)) { \
        sr_fmi3_unload(api);                                                               \
        return -1;                                                                         \
    }

int sr_fmi3_load(const char *binary_path, SR_Fmi3Api *api, char *error, size_t error_size)
{
    memset(api, 0, sizeof(*api));
#if defined(_WIN32)
    api->library = (void *)LoadLibraryA(binary_path);
    if (!api->library) {
        snprintf(error, error_size, "cannot load %s: Windows error %lu", binary_path,
                 (unsigned long)GetLastError());
        return -1;
    }
#else
    api->library = dlopen(binary_path, RTLD_NOW | RTLD_LOCAL);
    if (!api->library) {
        snprintf(error, error_size, "cannot load %s: %s", binary_path, dlerror());
        return -1;
    }
#endif
    RESOLVE(instantiate_co_simulation, "fmi3InstantiateCoSimulation");
    RESOLVE(free_instance, "fmi3FreeInstance");
    RESOLVE(set_debug_logging, "fmi3SetDebugLogging");
    RESOLVE(enter_initialization_mode, "fmi3EnterInitializationMode");
    RESOLVE(exit_initialization_mode, "fmi3ExitInitializationMode");
    RESOLVE(set_float64, "fmi3SetFloat64");
    RESOLVE(get_float64, "fmi3GetFloat64");
    RESOLVE(set_boolean, "fmi3SetBoolean");
    RESOLVE(get_boolean, "fmi3GetBoolean");
    RESOLVE(do_step, "fmi3DoStep");
    RESOLVE(terminate, "fmi3Terminate");
    return 0;
}

void sr_fmi3_unload(SR_Fmi3Api *api)
{
#if defined(_WIN32)
    if (api->library) FreeLibrary((HMODULE)api->library);
#else
    if (api->library) dlclose(api->library);
#endif
    memset(api, 0, sizeof(*api));
}
