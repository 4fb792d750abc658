// Sinew's C ABI for C#, in the shape a Unity native plugin uses: [DllImport] declarations of
// crates/sinew-capi/include/sinew.h (ABI 1), blittable [StructLayout(Sequential)] structs, and
// buffers passed as arrays (pinned by the marshaller for the call) or pinned GCHandles.
//
// Unity: put libsinew_capi.so / sinew_capi.dll / libsinew_capi.dylib under Assets/Plugins
// (on iOS link the static library and set Sinew.Native.Lib to "__Internal"). Mono / .NET:
// the library must be on the loader path (LD_LIBRARY_PATH, PATH, DYLD_LIBRARY_PATH).
//
// Thread contracts are the header's: a Model may be used from any thread; an Instance, World
// or Warp from one thread at a time.

using System;
using System.Runtime.InteropServices;
using System.Text;

namespace Sinew
{
    /// <summary>SinewStatus (uint32).</summary>
    public enum Status : uint
    {
        Ok = 0, ENull = 1, EInvalidArgument = 2, EStructSize = 3, EBufferTooSmall = 4,
        ENotFound = 5, EIo = 6, EModel = 7, EDeform = 8, EState = 9, EUtf8 = 10, EPanic = 11,
    }

    /// <summary>SinewSkinMethod (uint32).</summary>
    public enum SkinMethod : uint { Lbs = 0, Dqs = 1, Cor = 2 }

    [StructLayout(LayoutKind.Sequential)]
    public struct InstanceDesc
    {
        public uint StructSize;
        public int Clip;
        public float Time;
        public float Speed;
        public uint SkinMethod;
        public uint Flags;
        public ulong Id;
    }

    [StructLayout(LayoutKind.Sequential)]
    public struct AdvanceResult
    {
        public uint StructSize;
        public uint EventCount;
        public float RootX, RootY, RootZ;
        public float RootYaw;
    }

    [StructLayout(LayoutKind.Sequential)]
    public struct MeshInfo
    {
        public uint StructSize;
        public uint VertexCount;
        public uint IndexCount;
        public uint HasNormals;
        public uint HasTangents;
        public uint MorphTargets;
        public int Skin;
    }

    [StructLayout(LayoutKind.Sequential)]
    public struct VertexBuffer
    {
        public uint StructSize;
        public uint VertexCapacity;
        public IntPtr Positions;
        public IntPtr Normals;
        public IntPtr Tangents;
        public uint PositionStride;
        public uint NormalStride;
        public uint TangentStride;
        public uint Reserved;
    }

    public static class Native
    {
        public const string Lib = "sinew_capi";
        public const uint AbiVersion = 1;

        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern uint sinew_abi_version();
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern Status sinew_last_error(byte[] buf, UIntPtr len, out UIntPtr written);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern Status sinew_model_load(byte[] utf8Path, out IntPtr model);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern Status sinew_model_load_bytes(byte[] bytes, UIntPtr len, byte[] utf8Folder, byte[] utf8Name, out IntPtr model);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern void sinew_model_release(IntPtr model);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern Status sinew_model_clip_index(IntPtr model, byte[] utf8Name, out uint index);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern Status sinew_model_mesh_count(IntPtr model, out uint count);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern Status sinew_model_mesh_info(IntPtr model, uint mesh, ref MeshInfo info);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern Status sinew_instance_create(IntPtr model, ref InstanceDesc desc, out IntPtr instance);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern void sinew_instance_destroy(IntPtr instance);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern Status sinew_instance_play(IntPtr instance, uint clip);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern Status sinew_instance_cross_fade(IntPtr instance, uint clip, float duration);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern Status sinew_instance_set_speed(IntPtr instance, float speed);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern Status sinew_instance_seek(IntPtr instance, float time);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern Status sinew_instance_advance(IntPtr instance, double dt, ref AdvanceResult result);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern Status sinew_instance_evaluate(IntPtr instance);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern Status sinew_instance_deform(IntPtr instance);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern Status sinew_instance_read_mesh(IntPtr instance, uint mesh, ref VertexBuffer buffer, out uint needed);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern Status sinew_instance_palette_matrices(IntPtr instance, uint skin, [Out] float[] out12, uint capacity, out uint needed);
        [DllImport(Lib, CallingConvention = CallingConvention.Cdecl)]
        public static extern Status sinew_instance_palette_dual_quats(IntPtr instance, uint skin, [Out] float[] out8, uint capacity, out uint needed);
    }

    /// <summary>A failed call: its status and Sinew's message.</summary>
    public class SinewException : Exception
    {
        public readonly Status Status;
        public SinewException(Status s, string message) : base(s + ": " + message) { Status = s; }
    }

    public static class Api
    {
        internal static byte[] Utf8(string s)
        {
            if (s == null) return null;
            var b = Encoding.UTF8.GetBytes(s);
            Array.Resize(ref b, b.Length + 1);
            return b;
        }

        /// <summary>The thread's last error message.</summary>
        public static string LastError()
        {
            UIntPtr n;
            Native.sinew_last_error(null, UIntPtr.Zero, out n);
            var buf = new byte[(int)n.ToUInt64()];
            if (Native.sinew_last_error(buf, (UIntPtr)buf.Length, out n) != Status.Ok) return "";
            return Encoding.UTF8.GetString(buf, 0, (int)n.ToUInt64());
        }

        public static void Check(Status s)
        {
            if (s != Status.Ok) throw new SinewException(s, LastError());
        }
    }

    /// <summary>A shared, immutable character model (usable from any thread).</summary>
    public sealed class Model : IDisposable
    {
        public IntPtr Handle { get; private set; }

        public Model(string path)
        {
            if (Native.sinew_abi_version() != Native.AbiVersion)
                throw new InvalidOperationException("libsinew_capi has ABI " + Native.sinew_abi_version());
            IntPtr h;
            Api.Check(Native.sinew_model_load(Api.Utf8(path), out h));
            Handle = h;
        }

        public uint ClipIndex(string name)
        {
            uint i;
            Api.Check(Native.sinew_model_clip_index(Handle, Api.Utf8(name), out i));
            return i;
        }

        public uint MeshCount
        {
            get { uint n; Api.Check(Native.sinew_model_mesh_count(Handle, out n)); return n; }
        }

        public MeshInfo Mesh(uint mesh)
        {
            var info = new MeshInfo { StructSize = (uint)Marshal.SizeOf(typeof(MeshInfo)) };
            Api.Check(Native.sinew_model_mesh_info(Handle, mesh, ref info));
            return info;
        }

        public void Dispose()
        {
            if (Handle != IntPtr.Zero) Native.sinew_model_release(Handle);
            Handle = IntPtr.Zero;
        }
    }

    /// <summary>One character (one thread at a time).</summary>
    public sealed class Instance : IDisposable
    {
        public IntPtr Handle { get; private set; }

        public Instance(Model model, int clip, SkinMethod method)
        {
            var d = new InstanceDesc
            {
                StructSize = (uint)Marshal.SizeOf(typeof(InstanceDesc)),
                Clip = clip,
                Speed = 1.0f,
                SkinMethod = (uint)method,
            };
            IntPtr h;
            Api.Check(Native.sinew_instance_create(model.Handle, ref d, out h));
            Handle = h;
        }

        public void CrossFade(uint clip, float duration) { Api.Check(Native.sinew_instance_cross_fade(Handle, clip, duration)); }

        /// <summary>Advances the clocks; returns the events crossed and the root motion.</summary>
        public AdvanceResult Advance(double dt)
        {
            var r = new AdvanceResult { StructSize = (uint)Marshal.SizeOf(typeof(AdvanceResult)) };
            Api.Check(Native.sinew_instance_advance(Handle, dt, ref r));
            return r;
        }

        public void Evaluate() { Api.Check(Native.sinew_instance_evaluate(Handle)); }
        public void Deform() { Api.Check(Native.sinew_instance_deform(Handle)); }

        /// <summary>Copies mesh `mesh`'s deformed positions (xyz per vertex) into `positions`
        /// (and normals when non-null), pinned for the call.</summary>
        public void ReadMesh(uint mesh, float[] positions, float[] normals)
        {
            var p = GCHandle.Alloc(positions, GCHandleType.Pinned);
            var n = normals != null ? GCHandle.Alloc(normals, GCHandleType.Pinned) : default(GCHandle);
            try
            {
                var vb = new VertexBuffer
                {
                    StructSize = (uint)Marshal.SizeOf(typeof(VertexBuffer)),
                    VertexCapacity = (uint)(positions.Length / 3),
                    Positions = p.AddrOfPinnedObject(),
                    Normals = normals != null ? n.AddrOfPinnedObject() : IntPtr.Zero,
                };
                uint needed;
                Api.Check(Native.sinew_instance_read_mesh(Handle, mesh, ref vb, out needed));
            }
            finally
            {
                p.Free();
                if (normals != null) n.Free();
            }
        }

        public void Dispose()
        {
            if (Handle != IntPtr.Zero) Native.sinew_instance_destroy(Handle);
            Handle = IntPtr.Zero;
        }
    }
}
