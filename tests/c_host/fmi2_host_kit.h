/* What the tests' FMI 2.0 C hosts (fmi2_host.c, Co-Simulation; fmi2_me_host.c, Model
 * Exchange) share: loading an FMU's library (dlopen with RTLD_LOCAL, or LoadLibrary when
 * built for Windows with mingw-w64), its functions by name, the logger, value references
 * from the command line and the resources folder's URI. Each host includes it once; every
 * function is static. */

#ifndef FMI2_HOST_KIT_H
#define FMI2_HOST_KIT_H

#ifdef _WIN32
#include <windows.h>
#else
#include <dlfcn.h>
#endif
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifdef _WIN32
typedef HMODULE Library;
static Library open_library(const char *path) { return LoadLibraryA(path); }
static void *symbol(Library library, const char *name) {
    return (void *)GetProcAddress(library, name);
}
static const char *load_error(void) { return "LoadLibrary failed"; }
#else
typedef void *Library;
static Library open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *symbol(Library library, const char *name) { return dlsym(library, name); }
static const char *load_error(void) { return dlerror(); }
#endif

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    fprintf(stderr, "[%s] %s (status %d): %s\n", category, name, (int)status, message);
}

/* The library's function name; a host whose library lacks it ends (exit 1), saying so. */
static void *need(const char *host, Library library, const char *name) {
    void *f = symbol(library, name);
    if (f == NULL) { fprintf(stderr, "%s: the library has no %s\n", host, name); exit(1); }
    return f;
}

/* "1,2,3" into refs (at most max), their count into *n; 0 and a message for anything but
 * value references separated by commas. */
static int parse_refs(const char *host, const char *text, fmi2ValueReference *refs,
                      size_t max, size_t *n) {
    *n = 0;
    const char *item = text;
    while (*item) {
        char *end;
        unsigned long value = strtoul(item, &end, 10);
        if (end == item || (*end != ',' && *end != '\0') || *n == max) {
            fprintf(stderr, "%s: %s is not allowed: value references are at most %zu "
                    "numbers, separated by commas\n", host, text, max);
            return 0;
        }
        refs[(*n)++] = (fmi2ValueReference)value;
        item = *end ? end + 1 : end;
    }
    return 1;
}

/* The FMU's resources folder as a file URI, from the path of its library
 * (<fmu>/binaries/<platform>/<model>.so): file:///C:/x/resources for a Windows path with
 * its drive (wine's Z:/...), file:///a/b/resources for an absolute POSIX path. */
static void resources_uri(const char *library, char *uri, size_t size) {
    char *cut;
    int drive = library[0] != '\0' && library[1] == ':';
    snprintf(uri, size, drive ? "file:///%s" : "file://%s", library);
    for (int up = 0; up < 3 && (cut = strrchr(uri, '/')) != NULL; up++) *cut = '\0';
    strncat(uri, "/resources", size - strlen(uri) - 1);
}

#endif
