/*
 * A user-space fake of two UVC webcams, for testing stereopilot's V4L2 capture without a
 * camera or a kernel module: preloaded (LD_PRELOAD), it answers open/ioctl/mmap/poll/close
 * for the device paths it is given and passes every other call through to the C library.
 *
 * FAKE_V4L2="PATH=STREAM[,FAULT...];PATH=STREAM..." where STREAM is a file written by the
 * tests (tests/common/fake_v4l2.rs):
 *
 *     FAKEV4L2 <fourcc> <width> <height>\n   then per frame: u32 little-endian length, bytes
 *
 * and FAULT is one of
 *     drop@N     frame N is never delivered (the next one's sequence number jumps)
 *     corrupt@N  frame N's bytes are replaced by garbage (a corrupt MJPEG frame)
 *     vanish@N   after N frames the device is gone: ioctls fail with ENODEV, poll says
 *                POLLHUP, and opening it fails with ENOENT
 *     loop       start again after the last frame (else the stream stalls there)
 *
 * FAKE_V4L2_ONE_BUS=1 puts both on one USB controller (bus_info usb-fake.1-1, -2).
 * FAKE_V4L2_TRACE=1 prints every request it answers, with the result, on stderr.
 *
 * Like a UVC camera it offers its format at its size, and 640x480 too (which it refuses
 * to stream), 30 and 15 fps, three controls (brightness, auto exposure as a menu, auto
 * white balance) and mmap streaming with monotonic timestamps. Frame k of every device
 * is due at T0 + k / fps, T0 being the process's first STREAMON, and stamped with that
 * time; no frame is lost for a late reader, so what is delivered depends only on the
 * stream and the faults. The devices' paths must exist as files (the tests create them).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/types.h>
#include <time.h>
#include <unistd.h>

#define MAX_DEVICES 4
#define MAX_BUFFERS 8
#define MAX_FAULTS 16

struct frame {
    uint32_t len;
    unsigned char *data;
};

struct device {
    char path[256];
    uint32_t fourcc, width, height;
    struct frame *frames;
    size_t nframes;
    int drop[MAX_FAULTS], ndrop;
    int corrupt[MAX_FAULTS], ncorrupt;
    long vanish_at; /* -1: never */
    int loop;
    /* State that lasts across opens. */
    size_t next;       /* the next frame index */
    uint32_t sequence; /* the next sequence number */
    long delivered;
    int vanished;
    /* The open descriptor's state (one open at a time). */
    int fd;
    int streaming;
    uint32_t numerator, denominator;
    int32_t brightness, exposure_auto, wb_auto;
    uint32_t nbufs;
    uint32_t buflen;
    void *maps[MAX_BUFFERS];
    int queued[MAX_BUFFERS];
};

static struct device devices[MAX_DEVICES];
static int ndevices = -1;
static double t0 = -1;
static int trace;
/* The two capture threads call in at once: every fake call holds this. */
static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;

static int (*real_open)(const char *, int, ...);
static int (*real_open64)(const char *, int, ...);
static int (*real_openat)(int, const char *, int, ...);
static int (*real_close)(int);
static int (*real_ioctl)(int, unsigned long, ...);
static void *(*real_mmap)(void *, size_t, int, int, int, off_t);
static void *(*real_mmap64)(void *, size_t, int, int, int, off64_t);
static int (*real_poll)(struct pollfd *, nfds_t, int);

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static void die(const char *what, const char *detail) {
    fprintf(stderr, "fake_v4l2: %s: %s\n", what, detail);
    exit(97);
}

static void load_stream(struct device *d, const char *file) {
    FILE *f = fopen(file, "rb");
    if (!f)
        die("cannot open stream", file);
    char fourcc[5] = {0};
    if (fscanf(f, "FAKEV4L2 %4s %u %u", fourcc, &d->width, &d->height) != 3 || fgetc(f) != '\n')
        die("not a fake stream", file);
    d->fourcc = v4l2_fourcc(fourcc[0], fourcc[1], fourcc[2], fourcc[3]);
    size_t cap = 16;
    d->frames = calloc(cap, sizeof *d->frames);
    for (;;) {
        unsigned char len[4];
        if (fread(len, 1, 4, f) != 4)
            break;
        uint32_t n = len[0] | len[1] << 8 | len[2] << 16 | (uint32_t)len[3] << 24;
        if (d->nframes == cap) {
            cap *= 2;
            d->frames = realloc(d->frames, cap * sizeof *d->frames);
        }
        struct frame *fr = &d->frames[d->nframes];
        fr->len = n;
        fr->data = malloc(n ? n : 1);
        if (fread(fr->data, 1, n, f) != n)
            die("truncated stream", file);
        if (n > d->buflen)
            d->buflen = n;
        d->nframes++;
    }
    fclose(f);
    uint32_t bpp = d->fourcc == V4L2_PIX_FMT_YUYV ? 2 : 1;
    if (d->width * d->height * bpp > d->buflen)
        d->buflen = d->width * d->height * bpp;
}

/* Also run before main: the first call may come from anywhere (Rust's runtime polls). */
__attribute__((constructor)) static void init(void) {
    if (ndevices >= 0)
        return;
    ndevices = 0;
    real_open = dlsym(RTLD_NEXT, "open");
    real_open64 = dlsym(RTLD_NEXT, "open64");
    real_openat = dlsym(RTLD_NEXT, "openat");
    real_close = dlsym(RTLD_NEXT, "close");
    real_ioctl = dlsym(RTLD_NEXT, "ioctl");
    real_mmap = dlsym(RTLD_NEXT, "mmap");
    real_mmap64 = dlsym(RTLD_NEXT, "mmap64");
    real_poll = dlsym(RTLD_NEXT, "poll");
    trace = getenv("FAKE_V4L2_TRACE") != NULL;
    const char *spec = getenv("FAKE_V4L2");
    if (!spec)
        return;
    char *copy = strdup(spec), *save = NULL;
    for (char *entry = strtok_r(copy, ";", &save); entry && ndevices < MAX_DEVICES;
         entry = strtok_r(NULL, ";", &save)) {
        struct device *d = &devices[ndevices];
        memset(d, 0, sizeof *d);
        d->fd = -1;
        d->vanish_at = -1;
        d->numerator = 1;
        d->denominator = 30;
        d->brightness = 128;
        d->exposure_auto = 3;
        d->wb_auto = 1;
        char *eq = strchr(entry, '=');
        if (!eq)
            die("bad FAKE_V4L2 entry (PATH=STREAM)", entry);
        *eq = 0;
        snprintf(d->path, sizeof d->path, "%s", entry);
        char *save2 = NULL;
        char *file = strtok_r(eq + 1, ",", &save2);
        load_stream(d, file);
        for (char *fault = strtok_r(NULL, ",", &save2); fault; fault = strtok_r(NULL, ",", &save2)) {
            int n;
            if (sscanf(fault, "drop@%d", &n) == 1 && d->ndrop < MAX_FAULTS)
                d->drop[d->ndrop++] = n;
            else if (sscanf(fault, "corrupt@%d", &n) == 1 && d->ncorrupt < MAX_FAULTS)
                d->corrupt[d->ncorrupt++] = n;
            else if (sscanf(fault, "vanish@%d", &n) == 1)
                d->vanish_at = n;
            else if (strcmp(fault, "loop") == 0)
                d->loop = 1;
            else
                die("unknown fault", fault);
        }
        ndevices++;
    }
    free(copy);
}

static struct device *by_path(const char *path) {
    init();
    for (int i = 0; i < ndevices; i++)
        if (strcmp(devices[i].path, path) == 0)
            return &devices[i];
    return NULL;
}

static struct device *by_fd(int fd) {
    init();
    if (fd < 0)
        return NULL;
    for (int i = 0; i < ndevices; i++)
        if (devices[i].fd == fd)
            return &devices[i];
    return NULL;
}

static int fake_open_locked(struct device *d) {
    if (d->vanished) {
        errno = ENOENT;
        return -1;
    }
    if (d->fd >= 0) {
        errno = EBUSY;
        return -1;
    }
    int fd = real_open("/dev/null", O_RDWR | O_CLOEXEC);
    if (fd < 0)
        return -1;
    d->fd = fd;
    d->streaming = 0;
    d->nbufs = 0;
    memset(d->maps, 0, sizeof d->maps);
    memset(d->queued, 0, sizeof d->queued);
    return fd;
}

static int fake_open(struct device *d) {
    pthread_mutex_lock(&lock);
    int r = fake_open_locked(d);
    int e = errno;
    pthread_mutex_unlock(&lock);
    errno = e;
    return r;
}

int open(const char *path, int flags, ...) {
    struct device *d = by_path(path);
    if (d)
        return fake_open(d);
    va_list ap;
    va_start(ap, flags);
    mode_t mode = va_arg(ap, mode_t);
    va_end(ap);
    return real_open(path, flags, mode);
}

int open64(const char *path, int flags, ...) {
    struct device *d = by_path(path);
    if (d)
        return fake_open(d);
    va_list ap;
    va_start(ap, flags);
    mode_t mode = va_arg(ap, mode_t);
    va_end(ap);
    return real_open64(path, flags, mode);
}

int openat(int dirfd, const char *path, int flags, ...) {
    struct device *d = by_path(path);
    if (d)
        return fake_open(d);
    va_list ap;
    va_start(ap, flags);
    mode_t mode = va_arg(ap, mode_t);
    va_end(ap);
    return real_openat(dirfd, path, flags, mode);
}

int close(int fd) {
    struct device *d = by_fd(fd);
    if (d) {
        /* The mappings were the caller's to unmap; only forget them. */
        pthread_mutex_lock(&lock);
        d->fd = -1;
        d->streaming = 0;
        d->nbufs = 0;
        pthread_mutex_unlock(&lock);
    }
    return real_close(fd);
}

static void *fake_mmap(struct device *d, size_t len, off_t offset) {
    uint32_t index = (uint32_t)offset / 0x100000u;
    if (d->vanished || index >= d->nbufs || len > d->buflen || (uint32_t)offset % 0x100000u) {
        errno = EINVAL;
        return MAP_FAILED;
    }
    void *p = real_mmap(NULL, len, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
    if (p != MAP_FAILED)
        d->maps[index] = p;
    return p;
}

void *mmap(void *addr, size_t len, int prot, int flags, int fd, off_t offset) {
    struct device *d = by_fd(fd);
    if (d)
        return fake_mmap(d, len, offset);
    return real_mmap(addr, len, prot, flags, fd, offset);
}

void *mmap64(void *addr, size_t len, int prot, int flags, int fd, off64_t offset) {
    struct device *d = by_fd(fd);
    if (d)
        return fake_mmap(d, len, (off_t)offset);
    return real_mmap64(addr, len, prot, flags, fd, offset);
}

static int contains(const int *v, int n, int x) {
    for (int i = 0; i < n; i++)
        if (v[i] == x)
            return 1;
    return 0;
}

static double period(const struct device *d) {
    return d->denominator ? (double)d->numerator / d->denominator : 1.0 / 30;
}

/* Skips dropped frames and wraps a looping stream; whether a frame is left. */
static int settle(struct device *d) {
    for (;;) {
        if (d->next >= d->nframes) {
            if (!d->loop || d->nframes == 0)
                return 0;
            d->next = 0;
        }
        if (!contains(d->drop, d->ndrop, (int)d->next))
            return 1;
        d->next++;
        d->sequence++;
    }
}

#define NEVER 1e9

/* Seconds until the next frame is due (<= 0: due), or NEVER when none will come. */
static double due_in(struct device *d) {
    if (d->vanished)
        return 0;
    int queued = 0;
    for (uint32_t i = 0; i < d->nbufs; i++)
        queued |= d->queued[i];
    if (!d->streaming || !queued || !settle(d))
        return NEVER;
    return t0 + d->sequence * period(d) - now_s();
}

static int fail(int e) {
    errno = e;
    return -1;
}

static void name(void *dst, size_t n, const char *s) {
    memset(dst, 0, n);
    snprintf(dst, n, "%s", s);
}

static int control(struct device *d, unsigned long req, struct v4l2_control *c) {
    int32_t *v, lo, hi;
    switch (c->id) {
    case V4L2_CID_BRIGHTNESS: v = &d->brightness; lo = 0; hi = 255; break;
    case V4L2_CID_EXPOSURE_AUTO: v = &d->exposure_auto; lo = 1; hi = 3; break;
    case V4L2_CID_AUTO_WHITE_BALANCE: v = &d->wb_auto; lo = 0; hi = 1; break;
    default: return fail(EINVAL);
    }
    if (req == VIDIOC_G_CTRL) {
        c->value = *v;
        return 0;
    }
    if (c->value < lo || c->value > hi || (c->id == V4L2_CID_EXPOSURE_AUTO && c->value == 2))
        return fail(ERANGE);
    *v = c->value;
    return 0;
}

static const uint32_t control_ids[] = {V4L2_CID_BRIGHTNESS, V4L2_CID_AUTO_WHITE_BALANCE,
                                       V4L2_CID_EXPOSURE_AUTO};

static int query_control(struct v4l2_queryctrl *q) {
    uint32_t id = q->id;
    int next = (id & V4L2_CTRL_FLAG_NEXT_CTRL) != 0;
    id &= ~V4L2_CTRL_FLAG_NEXT_CTRL;
    int found = -1;
    for (int i = 0; i < 3; i++) {
        if (next ? control_ids[i] > id : control_ids[i] == id) {
            if (found < 0 || control_ids[i] < control_ids[found])
                found = i;
        }
    }
    if (found < 0)
        return fail(EINVAL);
    memset(q, 0, sizeof *q);
    q->id = control_ids[found];
    switch (q->id) {
    case V4L2_CID_BRIGHTNESS:
        q->type = V4L2_CTRL_TYPE_INTEGER;
        name(q->name, sizeof q->name, "Brightness");
        q->minimum = 0; q->maximum = 255; q->step = 1; q->default_value = 128;
        break;
    case V4L2_CID_AUTO_WHITE_BALANCE:
        q->type = V4L2_CTRL_TYPE_BOOLEAN;
        name(q->name, sizeof q->name, "White Balance, Automatic");
        q->minimum = 0; q->maximum = 1; q->step = 1; q->default_value = 1;
        break;
    default:
        q->type = V4L2_CTRL_TYPE_MENU;
        name(q->name, sizeof q->name, "Auto Exposure");
        q->minimum = 0; q->maximum = 3; q->step = 1; q->default_value = 3;
        break;
    }
    return 0;
}

static int query_menu(struct v4l2_querymenu *m) {
    static const char *items[] = {NULL, "Manual Mode", NULL, "Aperture Priority Mode"};
    if (m->id != V4L2_CID_EXPOSURE_AUTO || m->index > 3 || !items[m->index])
        return fail(EINVAL);
    name(m->name, sizeof m->name, items[m->index]);
    return 0;
}

static int dequeue(struct device *d, struct v4l2_buffer *b) {
    if (due_in(d) > 0)
        return fail(EAGAIN);
    uint32_t i;
    for (i = 0; i < d->nbufs && !d->queued[i]; i++)
        ;
    const struct frame *fr = &d->frames[d->next];
    unsigned char *dst = d->maps[i];
    if (!dst)
        return fail(EINVAL);
    memcpy(dst, fr->data, fr->len);
    if (contains(d->corrupt, d->ncorrupt, (int)d->next))
        for (uint32_t k = 0; k < fr->len; k++)
            dst[k] = (unsigned char)(k * 37 + 11);
    double due = t0 + d->sequence * period(d);
    memset(b, 0, sizeof *b);
    b->index = i;
    b->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b->memory = V4L2_MEMORY_MMAP;
    b->bytesused = fr->len;
    b->length = d->buflen;
    b->field = V4L2_FIELD_NONE;
    b->flags = V4L2_BUF_FLAG_MAPPED | V4L2_BUF_FLAG_DONE | V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
    b->timestamp.tv_sec = (long)due;
    b->timestamp.tv_usec = (long)((due - (long)due) * 1e6);
    b->sequence = d->sequence;
    b->m.offset = i * 0x100000u;
    d->queued[i] = 0;
    d->next++;
    d->sequence++;
    d->delivered++;
    if (d->vanish_at >= 0 && d->delivered >= d->vanish_at)
        d->vanished = 1;
    return 0;
}

static int fake_ioctl(struct device *d, unsigned long req, void *arg) {
    if (d->vanished)
        return fail(ENODEV);
    switch (req) {
    case VIDIOC_QUERYCAP: {
        struct v4l2_capability *c = arg;
        memset(c, 0, sizeof *c);
        name(c->driver, sizeof c->driver, "uvcvideo");
        name(c->card, sizeof c->card, "Fake Webcam");
        /* Each on a controller of its own, or ports of one (FAKE_V4L2_ONE_BUS). */
        int n = (int)(d - devices) + 1;
        if (getenv("FAKE_V4L2_ONE_BUS"))
            snprintf((char *)c->bus_info, sizeof c->bus_info, "usb-fake.1-%d", n);
        else
            snprintf((char *)c->bus_info, sizeof c->bus_info, "usb-fake.%d-1", n);
        c->version = 0x060100;
        c->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
        c->capabilities = c->device_caps | V4L2_CAP_DEVICE_CAPS;
        return 0;
    }
    case VIDIOC_ENUM_FMT: {
        struct v4l2_fmtdesc *f = arg;
        if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || f->index > 0)
            return fail(EINVAL);
        uint32_t index = f->index, type = f->type;
        memset(f, 0, sizeof *f);
        f->index = index;
        f->type = type;
        f->pixelformat = d->fourcc;
        if (d->fourcc == V4L2_PIX_FMT_MJPEG)
            f->flags = V4L2_FMT_FLAG_COMPRESSED;
        name(f->description, sizeof f->description,
             d->fourcc == V4L2_PIX_FMT_YUYV ? "YUYV 4:2:2" : "Motion-JPEG");
        return 0;
    }
    case VIDIOC_ENUM_FRAMESIZES: {
        struct v4l2_frmsizeenum *s = arg;
        if (s->pixel_format != d->fourcc || s->index > 1)
            return fail(EINVAL);
        s->type = V4L2_FRMSIZE_TYPE_DISCRETE;
        s->discrete.width = s->index == 0 ? d->width : 640;
        s->discrete.height = s->index == 0 ? d->height : 480;
        return 0;
    }
    case VIDIOC_ENUM_FRAMEINTERVALS: {
        struct v4l2_frmivalenum *i = arg;
        if (i->pixel_format != d->fourcc || i->index > 1)
            return fail(EINVAL);
        i->type = V4L2_FRMIVAL_TYPE_DISCRETE;
        i->discrete.numerator = 1;
        i->discrete.denominator = i->index == 0 ? 30 : 15;
        return 0;
    }
    case VIDIOC_G_FMT:
    case VIDIOC_S_FMT: {
        struct v4l2_format *f = arg;
        if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE)
            return fail(EINVAL);
        if (d->streaming && req == VIDIOC_S_FMT)
            return fail(EBUSY);
        /* Whatever was asked, the driver answers with what it streams. */
        memset(&f->fmt.pix, 0, sizeof f->fmt.pix);
        f->fmt.pix.width = d->width;
        f->fmt.pix.height = d->height;
        f->fmt.pix.pixelformat = d->fourcc;
        f->fmt.pix.field = V4L2_FIELD_NONE;
        f->fmt.pix.bytesperline = d->fourcc == V4L2_PIX_FMT_YUYV ? d->width * 2 : 0;
        f->fmt.pix.sizeimage = d->buflen;
        f->fmt.pix.colorspace = V4L2_COLORSPACE_SRGB;
        return 0;
    }
    case VIDIOC_G_PARM:
    case VIDIOC_S_PARM: {
        struct v4l2_streamparm *p = arg;
        if (p->type != V4L2_BUF_TYPE_VIDEO_CAPTURE)
            return fail(EINVAL);
        if (req == VIDIOC_S_PARM) {
            /* The nearer of 30 and 15 fps. */
            struct v4l2_fract t = p->parm.capture.timeperframe;
            double fps = t.numerator ? (double)t.denominator / t.numerator : 30;
            d->numerator = 1;
            d->denominator = fps > 22.5 ? 30 : 15;
        }
        memset(&p->parm, 0, sizeof p->parm);
        p->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
        p->parm.capture.timeperframe.numerator = d->numerator;
        p->parm.capture.timeperframe.denominator = d->denominator;
        p->parm.capture.readbuffers = 0;
        return 0;
    }
    case VIDIOC_QUERYCTRL:
        return query_control(arg);
    case VIDIOC_QUERYMENU:
        return query_menu(arg);
    case VIDIOC_G_CTRL:
    case VIDIOC_S_CTRL:
        return control(d, req, arg);
    case VIDIOC_REQBUFS: {
        struct v4l2_requestbuffers *r = arg;
        if (r->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || r->memory != V4L2_MEMORY_MMAP)
            return fail(EINVAL);
        if (d->streaming)
            return fail(EBUSY);
        if (r->count > MAX_BUFFERS)
            r->count = MAX_BUFFERS;
        d->nbufs = r->count;
        memset(d->queued, 0, sizeof d->queued);
        memset(d->maps, 0, sizeof d->maps);
        r->capabilities = V4L2_BUF_CAP_SUPPORTS_MMAP;
        return 0;
    }
    case VIDIOC_QUERYBUF:
    case VIDIOC_QBUF: {
        struct v4l2_buffer *b = arg;
        if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->memory != V4L2_MEMORY_MMAP ||
            b->index >= d->nbufs)
            return fail(EINVAL);
        if (req == VIDIOC_QBUF) {
            if (d->queued[b->index])
                return fail(EINVAL);
            d->queued[b->index] = 1;
        }
        b->length = d->buflen;
        b->m.offset = b->index * 0x100000u;
        b->flags = V4L2_BUF_FLAG_MAPPED | (d->queued[b->index] ? V4L2_BUF_FLAG_QUEUED : 0);
        return 0;
    }
    case VIDIOC_DQBUF:
        return dequeue(d, arg);
    case VIDIOC_STREAMON:
    case VIDIOC_STREAMOFF:
        if (*(int *)arg != V4L2_BUF_TYPE_VIDEO_CAPTURE)
            return fail(EINVAL);
        if (req == VIDIOC_STREAMON) {
            if (t0 < 0)
                t0 = now_s();
            d->streaming = 1;
        } else {
            d->streaming = 0;
            memset(d->queued, 0, sizeof d->queued);
        }
        return 0;
    default:
        return fail(ENOTTY);
    }
}

int ioctl(int fd, unsigned long req, ...) {
    va_list ap;
    va_start(ap, req);
    void *arg = va_arg(ap, void *);
    va_end(ap);
    struct device *d = by_fd(fd);
    if (!d)
        return real_ioctl(fd, req, arg);
    pthread_mutex_lock(&lock);
    int r = fake_ioctl(d, req, arg);
    int e = errno;
    if (trace)
        fprintf(stderr, "fake_v4l2: %s ioctl %#lx -> %s\n", d->path, req, r < 0 ? strerror(e) : "ok");
    pthread_mutex_unlock(&lock);
    errno = e;
    return r;
}

int poll(struct pollfd *fds, nfds_t n, int timeout_ms) {
    init();
    struct device *d = n == 1 ? by_fd(fds[0].fd) : NULL;
    if (!d)
        return real_poll(fds, n, timeout_ms);
    double limit = timeout_ms < 0 ? 1.0 : timeout_ms / 1000.0;
    pthread_mutex_lock(&lock);
    double wait = due_in(d);
    int vanished = d->vanished;
    pthread_mutex_unlock(&lock);
    if (vanished) {
        fds[0].revents = POLLERR | POLLHUP;
        return 1;
    }
    if (wait > limit) {
        struct timespec ts = {(time_t)limit, (long)((limit - (long)limit) * 1e9)};
        nanosleep(&ts, NULL);
        fds[0].revents = 0;
        return 0;
    }
    if (wait > 0) {
        struct timespec ts = {(time_t)wait, (long)((wait - (long)wait) * 1e9)};
        nanosleep(&ts, NULL);
    }
    fds[0].revents = POLLIN | POLLRDNORM;
    return 1;
}
