!> sph2p-solver: the standalone program. Same case files and same physics as the Python driver.
!>   sph2p-solver CASE_FILE [-o OUT.sphraw] [--threads N] [--quiet] [--overwrite] [--check]
!> Writes the raw stream format of docs/internals.md (read by sph2p.open, converted by sph2p convert)
!> and the resolved case beside it (OUT.sphraw.nml). Before the run it prints what `sph2p run` prints
!> (the particle count, the estimated steps and time, the large-run notice: sph2p_plan, the one source
!> of both), and on a terminal a progress line. --check reads and checks the case, prints that line
!> and writes nothing. Exit status: 0 ok, 2 bad case or arguments (including an output that exists
!> without --overwrite, or that is one of the inputs), 3 solver failure (the last good state is
!> written first), 4 I/O error or resources, 128 + the signal for SIGINT (130), SIGTERM (143) and
!> SIGHUP (129). Every error is one line on stderr. An existing output is never replaced without
!> --overwrite, and then only once the new run has ended whole: the new stream is written beside it
!> (OUT.PID.overwrite.tmp) and renamed over it at the end; a run that ends otherwise leaves the earlier
!> output as it was and keeps its own frames as STEM.unfinished.sphraw (the line says so). A new output
!> that ends without a complete frame is removed: no error leaves an empty or unreadable file. A file
!> the solver was given is never written. While it runs, OUT.sphraw.lock (pid, host, start time;
!> flock-held) keeps a second writer off the same output; it is removed on every exit the program
!> controls, and a lock left by a killed run is recognised as stale (its flock is gone) and replaced.
!> The run is cut into frames and core calls as the Python driver cuts it (sph2p_plan), and frames
!> carry the rates the symplectic integrator carries (raw version 3), so `sph2p run --resume` of a
!> converted stream continues it bit for bit.
!> Built with -Dmpi=enabled, `mpirun -n N sph2p-solver ...` decomposes the run over N ranks
!> (sph2p_mpi, docs/mpi.md): every rank reads the case and holds the whole state between output
!> frames, rank 0 alone touches the files; the result is bit for bit that of one process.
program sph2p_solver
!$ use omp_lib, only: omp_set_num_threads, omp_get_num_procs
  use, intrinsic :: iso_fortran_env, only: int32, int64, error_unit, output_unit
  use, intrinsic :: iso_c_binding, only: c_int, c_char, c_size_t, c_ptr, c_null_char
  use, intrinsic :: iso_c_binding, only: c_associated, c_intptr_t, c_loc, c_int32_t, c_int64_t, c_double
  use sph2p_constants, only: THREADS_CAP_MIN, RAW_VERSION, MARK_FRAME => RAW_MARK_FRAME, &
                        MARK_END => RAW_MARK_END, MARK_FRAME_CARRY => RAW_MARK_FRAME_CARRY, MAGIC => RAW_MAGIC
  use sph2p_posix, only: c_exit, c_getpid, c_gethostname, c_open, c_write, c_close, c_flock, c_unlink, &
                         c_rename, c_link, c_isatty, c_realpath
  use sph2p_kinds, only: dp, i8, ERR_OK, ERR_SOLVER, ERR_ALLOC, ERR_IO, MSG_LEN, int_str
  use sph2p_case, only: case_t, case_write
  use sph2p_model, only: model_t
  use sph2p_run, only: load_case, init_arrays, advance_arrays
  use sph2p_integrator, only: wtime
  use sph2p_params, only: NPROF, NINFO
  use sph2p_state, only: NCARRY
  use sph2p_plan, only: output_count, output_time, chunk_steps, run_estimate, duration_str
  use sph2p_signals, only: signals_install, signals_arm, signals_frames, signals_progress
  ! MPI (or its one-process stub, chosen by meson): start, stop, the run's communicator
  use sph2p_comm, only: comm_t
  use sph2p_mpi, only: par_init, par_finalize, par_abort, par_new_comm, PAR_MPI
  implicit none

  interface
    ! signal(2) with a handler given as a value (SIG_IGN)
    function c_signal_value(sig, handler) bind(c, name='signal') result(previous)
      import :: c_int, c_intptr_t
      integer(c_int), value :: sig
      integer(c_intptr_t), value :: handler
      integer(c_intptr_t) :: previous
    end function c_signal_value
  end interface

  integer(c_int), parameter :: O_RDONLY = 0, O_WRONLY = 1, LOCK_EX = 2, LOCK_NB = 4
  ! SIGXFSZ (25 on Linux, macOS and the BSDs), SIG_IGN: a write beyond a file-size limit then fails with
  ! EFBIG and is reported like a full disk, instead of killing the program with a backtrace
  integer(c_int), parameter :: SIGXFSZ = 25
  integer(c_intptr_t), parameter :: SIG_IGN = 1
  character(len=*), parameter :: USAGE = 'usage: sph2p-solver CASE_FILE [-o OUT.sphraw] '// &
                                 '[--threads N] [--quiet] [--overwrite] [--check]'
  character(len=4096) :: casefile, outfile, nmlfile, lockfile, arg, wout, wnml, keptfile, keptnml
  character(len=MSG_LEN) :: msg
  character(len=512) :: summary, notice
  character(len=400) :: iom
  type(case_t) :: c
  type(model_t) :: m
  integer :: nf, nw, n, ierr, k, nthreads, u, ios, nframes, stat, cap, chunk, taken, pid
  integer(int64) :: nthreads_arg
  integer(i8) :: nstep, nstep0, kframe, ntimes
  integer(c_int) :: lock_fd, out_fd
  integer(int64) :: nbytes
  logical :: quiet, overwrite, have_out, exists, unit_open, check_only, replacing, progress, made
  real(dp), allocatable, target :: x(:), y(:), vx(:), vy(:), rho(:), p(:), mass(:), conc(:)
  integer, allocatable :: phase(:)
  real(dp), allocatable, target :: carry(:, :)
  integer :: carry_ok
  integer(c_int32_t), allocatable, target :: phase32(:)
  real(dp) :: t, t_next, info(NINFO), prof(NPROF), w0, est_steps, est_dt, est_s, last_shown
  character(len=:), allocatable :: text
  class(comm_t), allocatable :: comm
  integer :: rank, nranks, moved, moved_all, rebalanced, rebalanced_all
  real(dp) :: halo_ratio, mpi_cpu, mpi_cpu_all
  logical :: all_ranks, root

  ! all_ranks: a failure every rank meets alike (arguments, case, solver) exits cleanly on all of them
  all_ranks = .true.
  call par_init(rank, nranks, ierr)
  root = rank == 0
  if (ierr /= 0) then
    write (error_unit, '(a)') 'sph2p-solver: MPI could not start'
    call c_exit(4_c_int)
  end if
  call signals_install()
  casefile = ''; outfile = ''; nthreads = 0; quiet = .false.; overwrite = .false.; have_out = .false.
  check_only = .false.; replacing = .false.; made = .false.; progress = .false.
  lock_fd = -1; out_fd = -1; unit_open = .false.; u = -1; nbytes = 0; nframes = 0
  wout = ''; wnml = ''; keptfile = ''; keptnml = ''
  if (c_signal_value(SIGXFSZ, SIG_IGN) == -1) continue  ! SIG_ERR: keep the default
  cap = THREADS_CAP_MIN
!$ cap = max(THREADS_CAP_MIN, 4*omp_get_num_procs())
  k = 1
  do while (k <= command_argument_count())
    call get_command_argument(k, arg)
    select case (trim(arg))
    case ('-o', '--output')
      if (k == command_argument_count()) call fail(2, trim(arg)//' needs a file name')
      k = k + 1; call get_command_argument(k, outfile); have_out = .true.
    if (outfile == '') call fail(2, '-o: the output file name is empty; give a file name, e.g. -o run.sphraw')
    case ('--threads')
      if (k == command_argument_count()) call fail(2, '--threads needs an integer')
      k = k + 1; call get_command_argument(k, arg)
      read (arg, *, iostat=ios) nthreads_arg
      if (ios /= 0) call fail(2, '--threads '//trim(arg)//': needs an integer (0 = all cores)')
      if (nthreads_arg < 0 .or. nthreads_arg > cap) then
        write (msg, '(a,a,a,i0,a)') '--threads ', trim(arg), ': allowed 0 (all cores) .. ', cap, &
          ' (256, or 4 x the cores if more)'
        call fail(2, msg)
      end if
      nthreads = int(nthreads_arg)
    case ('--quiet', '-q')
      quiet = .true.
    case ('--overwrite')
      overwrite = .true.
    case ('--check')
      check_only = .true.
    case ('-h', '--help')
      write (output_unit, '(a)') USAGE
      if (PAR_MPI) write (output_unit, '(a)') 'built with MPI: mpirun -n N sph2p-solver CASE_FILE ... '// &
        '(docs/mpi.md)'
      call finish(0)
    case default
      if (arg(1:1) == '-' .and. len_trim(arg) > 1) call fail(2, 'unknown option '//trim(arg)//'; '//USAGE)
      if (casefile /= '') call fail(2, 'unexpected argument '//trim(arg)//'; '//USAGE)
      casefile = arg
    end select
    k = k + 1
  end do
  if (casefile == '') call fail(2, USAGE)
  quiet = quiet .or. .not. root  ! the progress lines: rank 0's
  if (.not. have_out) outfile = 'out.sphraw'
  if (directory_name(outfile)) then
    arg = outfile
    if (len_trim(arg) > 0) then
      if (arg(len_trim(arg):len_trim(arg)) /= '/') arg = trim(arg)//'/'
    end if
    call fail(2, trim(outfile)//': is a directory, not an output file; give a file name inside it, '// &
              'e.g. -o '//trim(arg)//'run.sphraw')
  end if
  nmlfile = trim(outfile)//'.nml'
  lockfile = trim(outfile)//'.lock'
  if (nthreads > 0) then
!$  call omp_set_num_threads(nthreads)
  end if

  inquire (file=trim(casefile), exist=exists)
  if (.not. exists) call fail(2, 'case file '//trim(casefile)//' does not exist')
  if (check_only) then  ! read and check the case, say what a run would be, write nothing
    call load_case(casefile, c, m, nf, nw, ierr, msg)
    if (ierr /= ERR_OK) then
      call fail(status_of(ierr), msg)
    end if
    call plan_lines()
    if (root) write (output_unit, '(a)') 'sph2p-solver: case '''//trim(c%name)//''', '//trim(summary)
    if (root .and. notice /= '') write (output_unit, '(a)') 'sph2p-solver: '//trim(notice)
    call finish(0)
  end if

  ! refuse before any work: an output that is an input, or one that exists without --overwrite
  all_ranks = .false.  ! rank 0 alone handles the output files (the routines return at once elsewhere)
  call refuse_input(outfile, 'the output')
  call refuse_input(nmlfile, 'the resolved namelist (OUT.nml)')
  call refuse_input(lockfile, 'the lock file (OUT.lock)')
  if (.not. overwrite) then
    call refuse_existing(outfile)
    call refuse_existing(nmlfile)
  end if
  call take_lock()
  call signals_arm('', '', trim(outfile), '', '', trim(lockfile), .false., root)  ! the lock alone so far
  all_ranks = .true.

  call load_case(casefile, c, m, nf, nw, ierr, msg)
  if (ierr /= ERR_OK) then
    call fail(status_of(ierr), msg)
  end if
  n = nf + nw
  call plan_lines()
  if (.not. quiet) then
    if (nranks > 1) then
      write (output_unit, '(a)') 'sph2p-solver: case '''//trim(c%name)//''', '//trim(summary)//', '// &
        int_str(nranks)//' MPI ranks -> '//trim(outfile)
    else
      write (output_unit, '(a)') 'sph2p-solver: case '''//trim(c%name)//''', '//trim(summary)//' -> '// &
        trim(outfile)
    end if
  end if
  if (root .and. notice /= '') write (output_unit, '(a)') 'sph2p-solver: '//trim(notice)
  progress = (.not. quiet) .and. root .and. c_isatty(2_c_int) == 1
  allocate (x(n), y(n), vx(n), vy(n), rho(n), p(n), mass(n), conc(n), phase(n), phase32(n), &
            carry(n, NCARRY), stat=stat)
  if (stat /= 0) then
    write (msg, '(a,i0,a,f0.1,a)') 'cannot allocate the arrays of ', n, ' particles (', &
      124.0_dp*real(n, dp)/2.0_dp**20, ' MiB); increase dx'
    call fail(4, msg)
  end if
  ! the carried rates: the core fills the fluid's rows; the walls' stay 0 (they were left as the
  ! allocation found them, so the stream's bytes differed between runs and rank counts)
  carry = 0.0_dp
  call init_arrays(c, m, n, x, y, vx, vy, rho, p, mass, conc, phase, ierr, msg)
  if (ierr /= ERR_OK) call fail(status_of(ierr), msg)
  if (.not. all(rho == rho)) call fail(4, 'the initial state could not be built (out of memory); increase dx')
  carry_ok = 0

  ! the files this run writes: the output itself, or with --overwrite of an existing output a stream
  ! beside it, put over it only when the run has ended whole
  all_ranks = .false.
  if (root) then
    pid = c_getpid()
    inquire (file=trim(outfile), exist=exists)
    replacing = overwrite .and. exists
    if (.not. replacing) then
      inquire (file=trim(nmlfile), exist=exists)
      replacing = overwrite .and. exists
    end if
    if (replacing) then
      wout = trim(outfile)//'.'//int_str(pid)//'.overwrite.tmp'
      wnml = trim(nmlfile)//'.'//int_str(pid)//'.overwrite.tmp'
      call unfinished_names()
    else
      wout = outfile; wnml = nmlfile
    end if
    call signals_arm(trim(wout), trim(wnml), trim(outfile), trim(keptfile), trim(keptnml), trim(lockfile), &
                     replacing, root)
    call signals_frames(0)
    made = .true.  ! from here on, what this run made is removed or kept on every exit (fail)
    call case_write(trim(wnml), c, ierr, msg)
    if (ierr /= ERR_OK) call fail(4, msg)
  end if
  text = '/'  ! the header's copy of the resolved case: rank 0's
  if (root) call read_text(trim(wnml), text)
  if (.not. ends_group(text)) &
    call fail(4, 'writing '//trim(nmlfile)//' failed (the file is cut short: the disk is full or a '// &
              'file-size limit was reached)')
  ! create the file with Fortran (status 'new' is exclusive: a file that appeared meanwhile is not
  ! replaced), then write it through write(2), whose every result is checked (gfortran 12 does not
  ! report a failed flush of a stream file: a full disk gave a cut-short file and exit 0)
  if (root) then
    open (newunit=u, file=trim(wout), access='stream', form='unformatted', status='new', &
          action='write', iostat=ios, iomsg=iom)
    if (ios /= 0) call fail(4, 'cannot write '//trim(outfile)//': '//trim(iom))
    close (u, iostat=ios, iomsg=iom)
    if (ios /= 0) call fail(4, 'cannot write '//trim(outfile)//': '//trim(iom))
    out_fd = c_open(trim(wout)//c_null_char, O_WRONLY)
    if (out_fd < 0) call fail(4, 'cannot open '//trim(outfile)//' for writing')
  end if
  unit_open = root
  call write_header()
  t = 0; nstep = 0; nframes = 0
  call write_frame()
  ntimes = output_count(c%t_end, c%dt_out)
  w0 = wtime(); last_shown = -1
  moved_all = 0; rebalanced_all = 0; mpi_cpu_all = 0
  ! frames at the output times (sph2p_plan), each reached in one call: the call builds its lists
  ! afresh, as the Python driver does at every output time, so both cut a run at the same steps
  do kframe = 1_i8, ntimes - 1_i8
    t_next = output_time(c%t_end, c%dt_out, kframe)
    if (t_next <= t) cycle
    call par_new_comm(comm)  ! a fresh decomposition for every call, balanced on its state
    if (.not. allocated(comm)) then
      call write_end(4, 'cannot allocate the communicator')
      call close_output()
      call fail(4, 'cannot allocate the communicator')
    end if
    nstep0 = nstep
    call advance_arrays(c, n, x, y, vx, vy, rho, p, mass, conc, phase, carry, carry_ok, t, nstep, &
                        t_next, huge(1), info, prof, ierr, msg, comm)
    if (ierr /= ERR_OK) then
      call write_frame()
      call write_end(3, msg)
      call close_output()
      all_ranks = .true.  ! every rank returned the same failure
      call fail(status_of(ierr), msg)
    end if
    taken = int(min(nstep - nstep0, int(huge(1), i8)))
    call comm%counters(moved, rebalanced, halo_ratio, mpi_cpu)
    moved_all = moved_all + moved; rebalanced_all = rebalanced_all + rebalanced
    mpi_cpu_all = mpi_cpu_all + mpi_cpu
    if (taken <= 0 .and. t < t_next) then
      write (msg, '(a,i0,a,es12.5,a,es12.5,a)') 'step ', nstep + 1, ', t = ', t, &
        ' s: the core made no progress towards t = ', t_next, ' s'
      call write_frame()
      call write_end(3, msg)
      call close_output()
      all_ranks = .true.
      call fail(3, msg)
    end if
    if (progress) call show_progress()
    call write_frame()
   if (.not. quiet .and. .not. progress) write (output_unit, '(a,f10.5,a,i10,a,es10.3,a,f8.1,a)') 't = ', t, &
      ' s  step ', nstep, '  dt ', info(2), ' s  wall ', wtime() - w0, ' s'
  end do
  call write_end(0, '')
  call close_output()
  if (replacing) call commit()
  all_ranks = .true.
  if (progress) then
    write (error_unit, '(a)') ''
    call signals_progress(.false.)
  end if
  if (.not. quiet) write (output_unit, '(a,i0,a,i0,a,es10.3,a)') 'done: ', n, ' particles, ', nstep, &
    ' steps, ', real(n, dp)*real(nstep, dp)/max(wtime() - w0, 1.0e-9_dp), ' particle-steps/s'
  if (nranks > 1 .and. .not. quiet) then
    write (output_unit, '(a,i0,a,i0,a,i0,a)') 'mpi: ', nranks, ' ranks, ', moved_all, &
      ' particle moves between ranks, ', rebalanced_all, ' re-balancings within a call'
    write (output_unit, '(a,f0.3,a,f0.2,a)') 'mpi: ', halo_ratio, ' halo particles per owned one, ', &
      mpi_cpu_all, ' CPU-s in exchanges and reductions (all ranks)'
  end if
  call finish(0)

contains

  !> Exit status of a core error code: 2 bad case, 3 solver failure, 4 I/O or memory.
  integer function status_of(code)
    integer, intent(in) :: code
    select case (code)
    case (ERR_SOLVER); status_of = 3
    case (ERR_IO); status_of = 4
    case (ERR_ALLOC); status_of = 4  ! resources: memory (the Python CLI refuses such a case before work)
    case default; status_of = 2
    end select
  end function status_of

  !> write(2) nb bytes at ptr; any short write stops the program (status 4).
  subroutine put(ptr, nb, what)
    type(c_ptr), intent(in) :: ptr
    integer(int64), intent(in) :: nb
    character(len=*), intent(in) :: what
    integer(c_intptr_t) :: r
    if (nb == 0) return
    r = c_write(out_fd, ptr, int(nb, c_size_t))
    if (r /= nb) then
      if (r > 0) nbytes = nbytes + r
      call write_failed(what)
    end if
    nbytes = nbytes + nb
  end subroutine put

  subroutine write_header()
    character(kind=c_char), allocatable, target :: head(:)
    integer(c_int32_t), target :: ints(3)
    integer :: i
    if (.not. root) return
    allocate (head(8 + len(text)), stat=stat)
    if (stat /= 0) call fail(4, 'cannot allocate the header')
    do i = 1, 8
      head(i) = MAGIC(i:i)
    end do
    ints = [int(RAW_VERSION, c_int32_t), int(n, c_int32_t), int(len(text), c_int32_t)]
    call put(c_loc(head(1)), 8_int64, 'the header')
    call put(c_loc(ints(1)), 12_int64, 'the header')
    do i = 1, len(text)
      head(8 + i) = text(i:i)
    end do
    call put(c_loc(head(9)), int(len(text), int64), 'the header')
  end subroutine write_header

  !> One frame (marker 3 with the carried rates when the integrator carries them, else 1).
  subroutine write_frame()
    integer(c_int32_t), target :: mark
    real(c_double), target :: tt
    integer(c_int64_t), target :: st
    integer(int64) :: nb
    if (.not. root) then  ! every rank counts the frames
      nframes = nframes + 1; return
    end if
    mark = MARK_FRAME
    if (carry_ok == 1) mark = MARK_FRAME_CARRY
    tt = t; st = nstep
    nb = 8_int64*n
    phase32 = int(phase, c_int32_t)
    call put(c_loc(mark), 4_int64, 'frame')
    call put(c_loc(tt), 8_int64, 'frame')
    call put(c_loc(st), 8_int64, 'frame')
    call put(c_loc(x(1)), nb, 'frame'); call put(c_loc(y(1)), nb, 'frame')
    call put(c_loc(vx(1)), nb, 'frame'); call put(c_loc(vy(1)), nb, 'frame')
    call put(c_loc(rho(1)), nb, 'frame'); call put(c_loc(p(1)), nb, 'frame')
    call put(c_loc(mass(1)), nb, 'frame'); call put(c_loc(conc(1)), nb, 'frame')
    call put(c_loc(phase32(1)), 4_int64*n, 'frame')
    if (carry_ok == 1) call put(c_loc(carry(1, 1)), 8_int64*n*NCARRY, 'frame')
    nframes = nframes + 1
    call signals_frames(nframes)
  end subroutine write_frame

  !> The end record: a reader tells a finished stream (status 0, or 3 with the solver's message) from
  !> one cut short by a kill or a failed write (no end record).
  subroutine write_end(status, text_)
    integer, intent(in) :: status
    character(len=*), intent(in) :: text_
    integer(c_int32_t), target :: ints(2), mlen
    integer(c_int64_t), target :: nfr
    character(kind=c_char), target :: buf(MSG_LEN)
    integer :: i
    if (.not. root) return
    ints = [int(MARK_END, c_int32_t), int(status, c_int32_t)]
    nfr = nframes
    mlen = int(min(len_trim(text_), MSG_LEN), c_int32_t)
    do i = 1, mlen
      buf(i) = text_(i:i)
    end do
    call put(c_loc(ints(1)), 8_int64, 'the end record')
    call put(c_loc(nfr), 8_int64, 'the end record')
    call put(c_loc(mlen), 4_int64, 'the end record')
    call put(c_loc(buf(1)), int(mlen, int64), 'the end record')
  end subroutine write_end

  subroutine close_output()
    if (.not. unit_open) return
    unit_open = .false.
    if (c_close(out_fd) /= 0) call fail(4, 'cannot close '//trim(outfile)//' (disk full?)')
    out_fd = -1
  end subroutine close_output

  !> A write of the stream failed: the disk is full or a file-size limit was reached (status 4).
  subroutine write_failed(what)
    character(len=*), intent(in) :: what
    character(len=MSG_LEN) :: line
    if (nframes == 0) then
      line = 'no room to write '//trim(outfile)//' ('//what//'): the disk is full or a file-size '// &
             'limit was reached'
    else
 write (line, '(a,a,a,i0,a,es12.5,a,i0,a)') 'no room to write ', trim(outfile), ': writing frame ', nframes, &
        ' (t = ', t, ' s) failed (the disk is full or a file-size limit was reached); the ', nframes, &
        ' frames before it are complete'
    end if
    call fail(4, line)
  end subroutine write_failed

  !> The estimate of the run (sph2p_plan: the numbers `sph2p run` prints) and the steps per call.
  subroutine plan_lines()
    call run_estimate(c, nf, nw, nthreads, est_steps, est_dt, est_s, summary, notice)
    chunk = chunk_steps(nf + nw)
  end subroutine plan_lines

  !> The progress line on the terminal (stderr), at most twice a second.
  subroutine show_progress()
    real(dp) :: now, done, eta
    character(len=200) :: line
    now = wtime()
    if (now - last_shown < 0.5_dp .and. t < c%t_end) return
    last_shown = now
    done = t/max(c%t_end, 1.0e-300_dp)
    eta = -1
    if (done > 0) eta = (now - w0)*(1 - done)/done
    write (line, '(a,es10.4,a,es10.4,a,f5.1,a,i0,a)') 'sph2p-solver: t = ', t, ' / ', c%t_end, ' s  ', &
      100*done, ' %  step ', nstep, '  ETA '
    if (eta >= 0) then
      line = trim(line)//' '//duration_str(eta)
    else
      line = trim(line)//' --'
    end if
    write (error_unit, '(a)', advance='no') achar(13)//trim(line)//'   '
    flush (error_unit)
    call signals_progress(.true.)
  end subroutine show_progress

  !> Whether the -o name can only be a directory: '', '.', '..', a name ending in '/', an existing folder.
  logical function directory_name(path)
    character(len=*), intent(in) :: path
    integer :: l
    logical :: isdir
    l = len_trim(path)
    directory_name = l == 0
    if (directory_name) return
    directory_name = path(l:l) == '/' .or. trim(path) == '.' .or. trim(path) == '..'
    if (l >= 2) directory_name = directory_name .or. path(max(1, l - 1):l) == '/.'
    if (l >= 3) directory_name = directory_name .or. path(max(1, l - 2):l) == '/..'
    if (directory_name) return
    inquire (file=trim(path)//'/.', exist=isdir)
    directory_name = isdir
  end function directory_name

  !> Whether namelist text s ends its group ('/' as the last character but blanks).
  logical function ends_group(s)
    character(len=*), intent(in) :: s
    integer :: i
    ends_group = .false.
    do i = len(s), 1, -1
      if (s(i:i) == ' ' .or. s(i:i) == achar(10) .or. s(i:i) == achar(13) .or. s(i:i) == achar(9)) cycle
      ends_group = s(i:i) == '/'
      return
    end do
  end function ends_group

  !> STEM.unfinished.SUFFIX (then -2, -3, ...): the first name free for both the stream and its .nml,
  !> where an overwrite that does not end whole keeps its frames.
  subroutine unfinished_names()
    integer :: dot, slash, j
    character(len=4096) :: stem, suffix, tag
    logical :: e1, e2
    slash = index(outfile, '/', back=.true.)
    dot = index(outfile, '.', back=.true.)
    if (dot > slash + 1) then
      stem = outfile(1:dot - 1); suffix = outfile(dot:)
    else
      stem = outfile; suffix = ''
    end if
    do j = 1, 999
      tag = '.unfinished'
      if (j > 1) tag = '.unfinished-'//int_str(j)
      keptfile = trim(stem)//trim(tag)//trim(suffix)
      keptnml = trim(keptfile)//'.nml'
      inquire (file=trim(keptfile), exist=e1)
      inquire (file=trim(keptnml), exist=e2)
      if (.not. (e1 .or. e2)) return
    end do
  end subroutine unfinished_names

  !> The run ended whole: its stream and namelist replace the earlier output (rename, one step each).
  subroutine commit()
    if (.not. root) return
    if (c_rename(trim(wout)//c_null_char, trim(outfile)//c_null_char) /= 0) &
      call fail(4, 'cannot put the new '//trim(outfile)//' in place (rename failed)')
    replacing = .false.; wout = outfile
    if (c_rename(trim(wnml)//c_null_char, trim(nmlfile)//c_null_char) /= 0) &
      call fail(4, 'cannot put the new '//trim(nmlfile)//' in place (rename failed)')
    wnml = nmlfile
    made = .false.
  end subroutine commit

  !> What a run that stops with an error leaves: nothing when no frame is complete; an overwrite's
  !> frames kept beside the earlier output. Returns the end of the error line that says so.
  function leave_outputs() result(note)
    character(len=:), allocatable :: note
    integer :: r
    note = ''
    if (.not. (made .and. root)) return
    made = .false.
    if (unit_open) then
      unit_open = .false.
      r = c_close(out_fd)
    end if
    if (nframes == 0) then
      r = c_unlink(trim(wout)//c_null_char)
      r = c_unlink(trim(wnml)//c_null_char)
      if (replacing) note = '; '//trim(outfile)//' is unchanged (the earlier result)'
      if (.not. replacing) note = '; nothing was written'
    else if (replacing) then
      note = '; '//trim(outfile)//' is unchanged (the earlier result); this run''s '//int_str(nframes)// &
             ' frames are in '//trim(wout)
      if (c_link(trim(wout)//c_null_char, trim(keptfile)//c_null_char) == 0) then
        r = c_unlink(trim(wout)//c_null_char)
   if (c_link(trim(wnml)//c_null_char, trim(keptnml)//c_null_char) == 0) r = c_unlink(trim(wnml)//c_null_char)
        note = '; '//trim(outfile)//' is unchanged (the earlier result); this run''s '//int_str(nframes)// &
               ' frames are in '//trim(keptfile)
      end if
    end if
  end function leave_outputs

  subroutine read_text(path, s)
    character(len=*), intent(in) :: path
    character(len=:), allocatable, intent(out) :: s
    integer :: uu, sz
    open (newunit=uu, file=path, access='stream', form='unformatted', status='old', action='read', &
          iostat=ios, iomsg=iom)
    if (ios /= 0) call fail(4, 'cannot read '//path//': '//trim(iom))
    inquire (unit=uu, size=sz)
    if (sz < 0) call fail(4, 'cannot read '//path//': size unknown')
    allocate (character(len=sz) :: s, stat=stat)
    if (stat /= 0) call fail(4, 'cannot allocate the text of '//path)
    read (uu, iostat=ios, iomsg=iom) s
    if (ios /= 0) call fail(4, 'cannot read '//path//': '//trim(iom))
    close (uu)
  end subroutine read_text

  !> Canonical absolute path of an existing file ('' when it does not exist or cannot be resolved).
  function canonical(path) result(r)
    character(len=*), intent(in) :: path
    character(len=4096) :: r
    character(kind=c_char) :: buf(4097)
    type(c_ptr) :: ptr
    integer :: i
    r = ''
    buf = c_null_char
    ptr = c_realpath(trim(path)//c_null_char, buf)
    if (.not. c_associated(ptr)) return
    do i = 1, 4096
      if (buf(i) == c_null_char) exit
      r(i:i) = buf(i)
    end do
  end function canonical

  !> Stop (status 2) when `path` is the case file: a file the solver was given is never written.
  subroutine refuse_input(path, what)
    character(len=*), intent(in) :: path, what
    character(len=4096) :: a, b
    if (.not. root) return
    a = canonical(path)
    b = canonical(casefile)
    if ((a /= '' .and. a == b) .or. trim(path) == trim(casefile)) &
      call fail(2, trim(path)//': '//what//' would overwrite the case file '//trim(casefile)// &
                '; choose another -o')
  end subroutine refuse_input

  subroutine refuse_existing(path)
    character(len=*), intent(in) :: path
    logical :: ex
    if (.not. root) return
    inquire (file=trim(path), exist=ex)
    if (ex) call fail(2, trim(path)//': exists (an earlier result?); give --overwrite to replace it or '// &
                      'choose another -o')
  end subroutine refuse_existing

  !> Create OUT.lock (exclusively) naming this run and hold an flock on it; a lock whose flock is
  !> free belongs to a run that died, and is replaced.
  subroutine take_lock()
    integer :: ul, attempt, pid
    integer(i8) :: lock_size
    integer(c_int) :: fd
    character(len=256) :: host, holder
    character(len=8) :: date
    character(len=10) :: time
    character(len=5) :: zone
    if (.not. root) return
    do attempt = 1, 3
      open (newunit=ul, file=trim(lockfile), status='new', action='write', iostat=ios, iomsg=iom)
      if (ios == 0) then
        pid = c_getpid()
        host = hostname()
        call date_and_time(date, time, zone)
        write (ul, '(a)', iostat=ios) 'sph2p output lock: a run is writing '//trim(outfile)
        if (ios == 0) write (ul, '(a,i0)', iostat=ios) 'pid=', pid
        if (ios == 0) write (ul, '(a)', iostat=ios) 'host='//trim(host)
        if (ios == 0) write (ul, '(a)', iostat=ios) 'started='//date(1:4)//'-'//date(5:6)//'-'//date(7:8)// &
          'T'//time(1:2)//':'//time(3:4)//':'//time(5:6)//zone(1:3)//':'//zone(4:5)
        if (ios == 0) write (ul, '(a)', iostat=ios) 'program=sph2p-solver'
        ! the lines are buffered, and gfortran does not report a failed flush at the close: the
        ! file's size says whether they reached the disk
        if (ios == 0) close (ul, iostat=ios)
        if (ios == 0) then
          inquire (file=trim(lockfile), size=lock_size, iostat=ios)
          if (ios == 0 .and. lock_size <= 0) ios = -1
        end if
        if (ios /= 0) then
          close (ul, status='delete', iostat=ios)
          open (newunit=ul, file=trim(lockfile), status='old', iostat=ios)
          if (ios == 0) close (ul, status='delete', iostat=ios)
          call fail(4, 'cannot write the lock file '//trim(lockfile)//' (the disk is full or a '// &
                    'file-size limit was reached)')
        end if
        lock_fd = c_open(trim(lockfile)//c_null_char, O_RDONLY)
        if (lock_fd >= 0) then
          if (c_flock(lock_fd, ior(LOCK_EX, LOCK_NB)) /= 0) continue  ! no flock here: the pid still names us
        end if
        return
      end if
      inquire (file=trim(lockfile), exist=exists)
      if (.not. exists) call fail(4, 'cannot create the lock file '//trim(lockfile)//': '//trim(iom))
      fd = c_open(trim(lockfile)//c_null_char, O_RDONLY)
      if (fd >= 0) then
        if (c_flock(fd, ior(LOCK_EX, LOCK_NB)) == 0) then  ! nobody holds it: a dead run's lock
          call sweep_dead_overwrite()
          ios = c_unlink(trim(lockfile)//c_null_char)
          ios = c_close(fd)
          cycle
        end if
        ios = c_close(fd)
      end if
      holder = lock_holder()
      call fail(2, trim(outfile)//': another run is writing it ('//trim(holder)// &
                '); wait for it to finish or choose another -o')
    end do
    call fail(4, 'cannot take the lock file '//trim(lockfile))
  end subroutine take_lock

  !> A dead run's lock names its pid and host: a solver killed during an --overwrite left its
  !> OUT.PID.overwrite.tmp pair beside the (untouched) earlier result; remove that pair. Only a
  !> lock of this host and of sph2p-solver is trusted for that (another host's pid is not ours).
  subroutine sweep_dead_overwrite()
    character(len=256) :: dead_pid, dead_host, started, prog
    character(len=4096) :: stale
    integer :: ios2
    call lock_fields(dead_pid, dead_host, started, prog)
    if (trim(prog) /= 'sph2p-solver' .or. trim(dead_host) /= trim(hostname())) return
    if (verify(trim(dead_pid), '0123456789') /= 0) return  ! '?': no pid line
    stale = trim(outfile)//'.'//trim(dead_pid)//'.overwrite.tmp'
    ios2 = c_unlink(trim(stale)//c_null_char)
    stale = trim(nmlfile)//'.'//trim(dead_pid)//'.overwrite.tmp'
    ios2 = c_unlink(trim(stale)//c_null_char)
  end subroutine sweep_dead_overwrite

  !> The lock file's fields (pid, host, start time, program; '?' for a missing one).
  subroutine lock_fields(pid, host, started, prog)
    character(len=256), intent(out) :: pid, host, started, prog
    character(len=256) :: line
    integer :: ul, ios2
    pid = '?'; host = '?'; started = '?'; prog = '?'
    open (newunit=ul, file=trim(lockfile), status='old', action='read', iostat=ios2)
    if (ios2 /= 0) return
    do
      read (ul, '(a)', iostat=ios2) line
      if (ios2 /= 0) exit
      if (index(line, 'pid=') == 1) pid = line(5:)
      if (index(line, 'host=') == 1) host = line(6:)
      if (index(line, 'started=') == 1) started = line(9:)
      if (index(line, 'program=') == 1) prog = line(9:)
    end do
    close (ul, iostat=ios2)
  end subroutine lock_fields

  !> 'pid N on HOST, started T (PROGRAM)' from the lock file's lines.
  function lock_holder() result(s)
    character(len=256) :: s, pid, host, started, prog
    call lock_fields(pid, host, started, prog)
    s = 'pid '//trim(pid)//' on '//trim(host)//', started '//trim(started)//', '//trim(prog)
  end function lock_holder

  function hostname() result(h)
    character(len=256) :: h
    character(kind=c_char) :: buf(256)
    integer :: i
    h = ''
    buf = c_null_char
    if (c_gethostname(buf, int(255, c_size_t)) /= 0) then
      h = '?'; return
    end if
    do i = 1, 255
      if (buf(i) == c_null_char) exit
      h(i:i) = buf(i)
    end do
  end function hostname

  subroutine release_lock()
    integer(c_int) :: r
    if (lock_fd == -1) return
    r = c_unlink(trim(lockfile)//c_null_char)
    if (lock_fd >= 0) r = c_close(lock_fd)
    lock_fd = -1
  end subroutine release_lock

  !> One line on stderr, the lock removed, then exit with `code` (no ERROR STOP banner or backtrace).
  !> On several ranks a failure every rank meets alike is printed by rank 0 and all exit; one met by
  !> rank 0 alone (the output files) stops the other ranks through MPI_Abort.
  subroutine fail(code, text_)
    integer, intent(in) :: code
    character(len=*), intent(in) :: text_
    character(len=:), allocatable :: note
    note = leave_outputs()
    if (progress) write (error_unit, '(a)') ''
    if (root .or. .not. all_ranks) write (error_unit, '(a)') 'sph2p-solver: '//trim(text_)//note
    if (.not. all_ranks) then
      call release_lock()
      flush (error_unit)
      call par_abort(code)
    end if
    call finish(code)
  end subroutine fail

  subroutine finish(code)
    integer, intent(in) :: code
    integer(c_int) :: r
    if (unit_open) then
      unit_open = .false.
      r = c_close(out_fd)
    end if
    call release_lock()
    flush (output_unit)
    flush (error_unit)
    call par_finalize()
    call c_exit(int(code, c_int))
  end subroutine finish
end program sph2p_solver
