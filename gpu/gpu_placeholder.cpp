namespace vox::gpu
{
} // namespace vox::gpu
