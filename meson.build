project('sph2p', ['c', 'fortran'],
  version: '0.1.0',
  meson_version: '>=1.4.0',
  default_options: ['buildtype=release', 'optimization=3', 'fortran_std=f2008', 'b_ndebug=if-release',
    'b_lto=true'])

py = import('python').find_installation(pure: false)
np_dep = dependency('numpy')
omp = dependency('openmp', language: 'fortran', required: false)

incdir_f2py = run_command(py, ['-c', 'import numpy.f2py; print(numpy.f2py.get_include())'],
  check: true).stdout().strip()

fflags = ['-funroll-loops', '-fno-range-check']
add_project_arguments(fflags, language: 'fortran')

core_src = files(
  'fortran/sph2p_kinds.f90',
  'fortran/sph2p_kernel.f90',
  'fortran/sph2p_case.f90',
  'fortran/sph2p_model.f90',
  'fortran/sph2p_geometry.f90',
  'fortran/sph2p_state.f90',
  'fortran/sph2p_neighbours.f90',
  'fortran/sph2p_forces.f90',
  'fortran/sph2p_surface.f90',
  'fortran/sph2p_boundary.f90',
  'fortran/sph2p_filter.f90',
  'fortran/sph2p_integrator.f90',
  'fortran/sph2p_run.f90',
)
core = static_library('sph2p_core', core_src, pic: true, dependencies: omp,
  include_directories: include_directories('fortran'))

api = files('fortran/sph2p_api.f90')
wrap = custom_target('f2py',
  input: api,
  output: ['_coremodule.c', '_core-f2pywrappers2.f90'],
  command: [py, '-m', 'numpy.f2py', '@INPUT@', '-m', '_core', '--lower', '--build-dir', '@OUTDIR@'])

py.extension_module('_core',
  [api, wrap, incdir_f2py / 'fortranobject.c'],
  link_with: core,
  dependencies: [np_dep, omp, declare_dependency(include_directories: include_directories(incdir_f2py))],
  link_language: 'fortran',
  install: true,
  subdir: 'sph2p')

executable('sph2p-solver', 'fortran/sph2p_solver.f90', link_with: core, dependencies: omp,
  link_language: 'fortran', install: true)

install_subdir('python/sph2p', install_dir: py.get_install_dir(), exclude_files: ['_core.so'])
install_subdir('cases', install_dir: py.get_install_dir() / 'sph2p')
