# The include layers of docs/ARCHITECTURE.md ("Layers"), checked on every
# `#include "..."` of host/ and kernels/: a file may include its own folder
# and folders of a lower rank only; folders of one rank are siblings and do
# not include each other; kernels/ includes nothing of host/. Quoted includes
# name paths from the source root, so a path outside host/<folder>/ and
# kernels/, or one that names no file, fails too (a stale path after a move).
# Run by ctest (unit_layers): cmake -DROOT=<source dir> -P tests/layers.cmake
if(NOT ROOT)
  message(FATAL_ERROR "layers.cmake: pass -DROOT=<source dir>")
endif()

# Rank of each folder, bottom up. A new folder of host/ needs its rank here.
set(rank_kernels 0)
set(rank_base 1)
set(rank_io 2)
set(rank_engine 2)
set(rank_scene 3)
set(rank_setup 4)
set(rank_analysis 4)
set(rank_app 5)
set(rank_python 6)

# The layer of a root-relative path: "kernels", a folder of host/, or "" for
# a path that is in neither.
function(layer_of path out)
  set(${out} "" PARENT_SCOPE)
  if(path MATCHES "^kernels/")
    set(${out} kernels PARENT_SCOPE)
  elseif(path MATCHES "^host/([^/]+)/")
    # ${CMAKE_MATCH_1} is expanded before if() runs: test it after the match.
    set(folder ${CMAKE_MATCH_1})
    if(DEFINED rank_${folder})
      set(${out} ${folder} PARENT_SCOPE)
    endif()
  endif()
endfunction()

file(GLOB_RECURSE files RELATIVE ${ROOT} ${ROOT}/host/* ${ROOT}/kernels/*)
list(FILTER files INCLUDE REGEX "\\.(hpp|cpp|h|cc|inl)$")
set(errors "")
set(checked 0)
foreach(f IN LISTS files)
  layer_of(${f} from)
  if(from STREQUAL "")
    string(APPEND errors "  ${f}: not in a layer folder (kernels/ or host/<folder>/ with a rank)\n")
    continue()
  endif()
  file(STRINGS ${ROOT}/${f} lines REGEX "^[ \t]*#[ \t]*include[ \t]*\"")
  foreach(line IN LISTS lines)
    string(REGEX REPLACE "^[ \t]*#[ \t]*include[ \t]*\"([^\"]*)\".*$" "\\1" inc "${line}")
    math(EXPR checked "${checked} + 1")
    layer_of(${inc} to)
    if(to STREQUAL "")
      string(APPEND errors "  ${f}: \"${inc}\" is not a path under kernels/ or a layer folder of host/\n")
    elseif(NOT EXISTS ${ROOT}/${inc})
      string(APPEND errors "  ${f}: \"${inc}\" names no file\n")
    elseif(from STREQUAL "kernels" AND NOT to STREQUAL "kernels")
      string(APPEND errors "  ${f}: kernels/ includes host/ (\"${inc}\")\n")
    elseif(NOT to STREQUAL from AND NOT rank_${to} LESS rank_${from})
      string(APPEND errors "  ${f} (${from}, rank ${rank_${from}}): \"${inc}\" is ${to}, rank ${rank_${to}}: not below\n")
    endif()
  endforeach()
endforeach()

list(LENGTH files nfiles)
if(errors)
  message(FATAL_ERROR "include layers violated:\n${errors}")
endif()
message(STATUS "include layers: ${checked} includes in ${nfiles} files, none upward")
